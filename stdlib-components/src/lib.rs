//! The standard component library: `.eham` files by domain, embedded at build time
//! so an installed `ehac` binary needs no library path.

use include_dir::{include_dir, Dir};

static LIBRARY: Dir<'_> = include_dir!("$CARGO_MANIFEST_DIR/lib");

/// Every library file as `(path relative to the library root, text)`, sorted by path.
pub fn files() -> Vec<(&'static str, &'static str)> {
    let mut out = Vec::new();
    collect(&LIBRARY, &mut out);
    out.sort_unstable();
    out
}

/// The top-level packages (directories) of the library, sorted: the prelude that
/// files of the root package see without an import.
pub fn packages() -> Vec<&'static str> {
    let mut out: Vec<&str> = LIBRARY.dirs().filter_map(|d| d.path().to_str()).collect();
    out.sort_unstable();
    out
}

fn collect(dir: &'static Dir<'static>, out: &mut Vec<(&'static str, &'static str)>) {
    for file in dir.files() {
        if file.path().extension().is_some_and(|e| e == "eham") {
            if let (Some(path), Some(text)) = (file.path().to_str(), file.contents_utf8()) {
                out.push((path, text));
            }
        }
    }
    for sub in dir.dirs() {
        collect(sub, out);
    }
}
