//! Finding and parsing sources: the embedded standard library, user library
//! directories (`--lib`, `EHAC_LIBRARY_PATH`) and the model file itself.

use std::path::{Path, PathBuf};

use ehac_compiler::Library;
use ehac_dsl::ast::{ComponentKind, File, Item};
use ehac_dsl::{Diagnostic, Diagnostics, SourceMap};

use crate::{CompileOptions, Error};

/// Environment variable with extra library directories, separated like `PATH`.
pub const LIBRARY_PATH_VAR: &str = "EHAC_LIBRARY_PATH";

pub fn load_file(path: &Path, options: &CompileOptions) -> Result<(SourceMap, Library, String), Error> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Error::new(
            Diagnostic::error("E0001", format!("cannot read `{}`: {e}", path.display())),
            SourceMap::new(),
        )
    })?;
    load_text(&path.display().to_string(), &text, options)
}

pub fn load_text(name: &str, text: &str, options: &CompileOptions) -> Result<(SourceMap, Library, String), Error> {
    let mut sources = SourceMap::new();
    let mut library = Library::new();
    let mut diags = Diagnostics::new();
    for (path, text) in ehac_stdlib::files() {
        add(&mut sources, &mut library, &mut diags, PathBuf::from(format!("std/{path}")), text.to_string());
    }
    let mut dirs = options.libraries.clone();
    if let Some(var) = std::env::var_os(LIBRARY_PATH_VAR) {
        dirs.extend(std::env::split_paths(&var).filter(|p| !p.as_os_str().is_empty()));
    }
    for dir in &dirs {
        match library_files(dir) {
            Ok(files) => {
                for file in files {
                    match std::fs::read_to_string(&file) {
                        Ok(text) => add(&mut sources, &mut library, &mut diags, file, text),
                        Err(e) => diags.push(Diagnostic::error("E0001", format!("cannot read `{}`: {e}", file.display()))),
                    }
                }
            }
            Err(e) => diags.push(Diagnostic::error("E0001", format!("cannot read library directory `{}`: {e}", dir.display()))),
        }
    }
    let id = sources.add(name, text.to_string());
    let model = match ehac_dsl::parse_file(id, text) {
        Ok(file) => {
            let model = pick_model(&file, options.model.as_deref());
            if let Err(d) = library.add_file(file) {
                diags.extend(d);
            }
            model
        }
        Err(d) => {
            diags.extend(d);
            None
        }
    };
    if !diags.is_empty() {
        return Err(Error::new(diags, sources));
    }
    match model {
        Some(m) => Ok((sources, library, m)),
        None => Err(Error::new(
            Diagnostic::error("E0002", format!("`{name}` declares no model")).with_help("declare a `model`, or pick a component with `--model NAME`"),
            sources,
        )),
    }
}

fn add(sources: &mut SourceMap, library: &mut Library, diags: &mut Diagnostics, name: PathBuf, text: String) {
    let id = sources.add(name, text);
    match ehac_dsl::parse_file(id, &sources.get(id).text) {
        Ok(file) => {
            if let Err(d) = library.add_file(file) {
                diags.extend(d);
            }
        }
        Err(d) => diags.extend(d),
    }
}

/// `.eham` files under `dir`, recursively, in a stable order.
fn library_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d)? {
            let path = entry?.path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "eham") {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

fn pick_model(file: &File, wanted: Option<&str>) -> Option<String> {
    if let Some(w) = wanted {
        return Some(w.to_string());
    }
    file.items.iter().rev().find_map(|item| match item {
        Item::Component(c) if c.kind == ComponentKind::Model => Some(c.name.name.clone()),
        _ => None,
    })
}
