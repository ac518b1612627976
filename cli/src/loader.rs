//! Finding and parsing sources: the embedded standard library, user library
//! directories (`--lib`, `EHAC_LIBRARY_PATH`) and the model file itself. A
//! library directory's subdirectories are packages (`ehac_compiler::library`); the
//! standard library's top-level packages are the prelude of the root package.

use std::path::{Path, PathBuf};

use ehac_compiler::Library;
use ehac_dsl::ast::{ComponentKind, Element, File, Item, TableData};
use ehac_dsl::{Diagnostic, Diagnostics, SourceMap};

use crate::{CompileOptions, Error};

/// Environment variable with extra library directories, separated like `PATH`.
pub const LIBRARY_PATH_VAR: &str = "EHAC_LIBRARY_PATH";

pub fn load_file(path: &Path, options: &CompileOptions) -> Result<(SourceMap, Library, String), Error> {
    let text = crate::files::read_text(path).map_err(|e| {
        Error::new(
            Diagnostic::error("E0001", format!("cannot read `{}`: {e}", path.display())),
            SourceMap::new(),
        )
    })?;
    load_text(&path.display().to_string(), &text, options)
}

pub fn load_text(name: &str, text: &str, options: &CompileOptions) -> Result<(SourceMap, Library, String), Error> {
    // A `lib` directory beside the model file is its project library.
    let beside = Path::new(name).parent().map(|d| d.join("lib")).filter(|d| d.is_dir());
    let (mut sources, mut library, mut diags) = load_libraries(options, beside);
    let id = sources.add(name, text.to_string());
    let dir = Path::new(name).parent().map(Path::to_path_buf).unwrap_or_default();
    let model = match ehac_dsl::parse_file(id, text) {
        Ok(mut file) => {
            load_tables(&mut file, &dir, &mut diags);
            let model = pick_model(&file, options.model.as_deref());
            if let Err(d) = library.add_file(file) {
                diags.extend(d);
            }
            diags.extend(library.check_imports());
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
            Diagnostic::error("E0002", format!("`{name}` declares no model"))
                .with_help("declare a `model`, or pick a component with `--model NAME`"),
            sources,
        )),
    }
}

/// The standard library, `extra` (a project library), the `--lib` directories and
/// those of `EHAC_LIBRARY_PATH`, parsed; errors are collected, not returned.
fn load_libraries(options: &CompileOptions, extra: Option<PathBuf>) -> (SourceMap, Library, Diagnostics) {
    let mut sources = SourceMap::new();
    let mut library = Library::new();
    let mut diags = Diagnostics::new();
    for (path, text) in ehac_stdlib::files() {
        let package = ehac_compiler::library::package_of(Path::new(path)).unwrap_or_default();
        add(
            &mut sources,
            &mut library,
            &mut diags,
            (PathBuf::from(format!("std/{path}")), package),
            text.to_string(),
        );
    }
    library.set_prelude(ehac_stdlib::packages().into_iter().map(String::from).collect());
    let mut dirs = options.libraries.clone();
    dirs.extend(extra.filter(|d| !options.libraries.contains(d)));
    if let Some(var) = std::env::var_os(LIBRARY_PATH_VAR) {
        dirs.extend(std::env::split_paths(&var).filter(|p| !p.as_os_str().is_empty()));
    }
    for dir in &dirs {
        match library_files(dir) {
            Ok(files) => {
                for file in files {
                    let relative = file.strip_prefix(dir).unwrap_or(&file);
                    let package = match ehac_compiler::library::package_of(relative) {
                        Ok(package) => package,
                        Err(e) => {
                            diags.push(
                                Diagnostic::error("E0254", format!("`{}`: {e}", file.display())).with_help(
                                    "a library directory's subdirectories are packages, named like components",
                                ),
                            );
                            continue;
                        }
                    };
                    match crate::files::read_text(&file) {
                        Ok(text) => add(&mut sources, &mut library, &mut diags, (file, package), text),
                        Err(e) => diags.push(Diagnostic::error(
                            "E0001",
                            format!("cannot read `{}`: {e}", file.display()),
                        )),
                    }
                }
            }
            Err(e) => diags.push(Diagnostic::error(
                "E0001",
                format!("cannot read library directory `{}`: {e}", dir.display()),
            )),
        }
    }
    (sources, library, diags)
}

/// Every library the options name, for `ehac doc`.
pub fn load_library(options: &CompileOptions) -> Result<(SourceMap, Library), Error> {
    let (sources, library, mut diags) = load_libraries(options, None);
    diags.extend(library.check_imports());
    if diags.is_empty() {
        Ok((sources, library))
    } else {
        Err(Error::new(diags, sources))
    }
}

/// Parses the file `name` of package `package` into `library`.
fn add(
    sources: &mut SourceMap,
    library: &mut Library,
    diags: &mut Diagnostics,
    (name, package): (PathBuf, String),
    text: String,
) {
    let dir = name.parent().map(Path::to_path_buf).unwrap_or_default();
    let id = sources.add(name, text);
    match ehac_dsl::parse_file(id, &sources.get(id).text) {
        Ok(mut file) => {
            load_tables(&mut file, &dir, diags);
            if let Err(d) = library.add_file_in(file, &package) {
                diags.extend(d);
            }
        }
        Err(d) => diags.extend(d),
    }
}

/// Replaces `file("...")` table data by the rows of that CSV file, found relative to
/// the directory of the declaring file.
fn load_tables(file: &mut File, dir: &Path, diags: &mut Diagnostics) {
    for item in &mut file.items {
        let Item::Component(c) = item else { continue };
        for element in &mut c.elements {
            let Element::Table(t) = element else { continue };
            let TableData::File { path, span } = &t.data else {
                continue;
            };
            let full = dir.join(path);
            match crate::files::read_text(&full) {
                Ok(text) => {
                    t.data = TableData::Rows {
                        rows: csv_rows(&text),
                        span: *span,
                    }
                }
                Err(e) => diags.push(
                    Diagnostic::error("E0003", format!("cannot read table file `{}`: {e}", full.display()))
                        .at(*span, "table data from here"),
                ),
            }
        }
    }
}

/// Numbers of a CSV table: cells separated by commas, semicolons or blanks; lines
/// that are empty, start with `#` or hold no number at all (headers) are skipped.
/// A cell that is not a number becomes NaN (the corner cell of a 2-D table).
fn csv_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            l.split(|c: char| c == ',' || c == ';' || c.is_whitespace())
                .filter(|c| !c.is_empty())
                .map(|c| c.trim_matches('"').parse::<f64>().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        })
        .filter(|row: &Vec<f64>| row.iter().any(|v| v.is_finite()))
        .collect()
}

/// `.eham` files under `dir`, recursively, in a stable order. A directory reached
/// again through a link (a cycle of links) is read once.
fn library_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        if !seen.insert(std::fs::canonicalize(&d)?) {
            continue;
        }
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
