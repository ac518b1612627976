//! Rebuilds the embedded library whenever a file under `lib/` changes.
fn main() {
    println!("cargo:rerun-if-changed=lib");
}
