//! Links SUNDIALS and KLU statically into the FMU runtime where their static
//! libraries are installed (Debian's libsundials-dev and libsuitesparse-dev ship
//! them), so that an FMU runs where they are not. `sundials-sys` asks for the
//! shared libraries by name; a search directory holding only the `.a` files,
//! searched before the system's, makes the linker take those. KLU and the
//! SuiteSparse libraries it needs come last on the command line, after the
//! SUNDIALS solvers that call them.

use std::path::{Path, PathBuf};

fn main() {
    let system = std::env::var("SUNDIALS_LIBRARY_DIR").unwrap_or_else(|_| "/usr/lib/x86_64-linux-gnu".into());
    let system = Path::new(&system);
    println!("cargo:rerun-if-env-changed=SUNDIALS_LIBRARY_DIR");
    println!("cargo:rerun-if-changed=build.rs");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let dir = out.join("static");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a directory in OUT_DIR");
    let suitesparse = ["klu", "amd", "colamd", "btf", "suitesparseconfig"];
    let Ok(entries) = std::fs::read_dir(system) else {
        println!(
            "cargo:warning=no {}: the FMU runtime links SUNDIALS dynamically",
            system.display()
        );
        return;
    };
    let sundials: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            name.starts_with("libsundials_") && name.ends_with(".a")
        })
        .collect();
    let klu: Vec<PathBuf> = suitesparse.iter().map(|l| system.join(format!("lib{l}.a"))).collect();
    if sundials.is_empty() || klu.iter().any(|p| !p.is_file()) {
        println!(
            "cargo:warning=static SUNDIALS or KLU libraries missing in {}: the FMU runtime links them dynamically",
            system.display()
        );
        return;
    }
    for lib in &sundials {
        let name = lib.file_name().expect("a file name");
        std::os::unix::fs::symlink(lib, dir.join(name)).expect("a symbolic link in OUT_DIR");
    }
    println!("cargo:rustc-link-search=native={}", dir.display());
    for lib in &klu {
        println!("cargo:rustc-link-arg-cdylib={}", lib.display());
    }
}
