//! One compilation, stage by stage: parse (standard library, user library, model),
//! `flatten`, `alias::eliminate`, `structure::analyze`, `lower::lower`, each timed,
//! with the sizes each stage leaves.
//!
//! The library is assembled here the way `ehac`'s loader does it (embedded
//! standard library, `.eham` files of a library directory, `file("...")` tables
//! read relative to their file), because the loader is private to the `ehac` crate.

use std::path::{Path, PathBuf};

use ehac_compiler::{alias, flatten, lower, structure, Library};
use ehac_dsl::ast::{ComponentKind, Element, File, Item, TableData};
use ehac_dsl::SourceMap;

use crate::measure::{time, vm_kib, Report};

fn render(d: &ehac_dsl::Diagnostics, sources: &SourceMap) -> String {
    ehac::render::to_string(d, sources)
}

fn add(
    sources: &mut SourceMap,
    library: &mut Library,
    (name, package): (PathBuf, &str),
    text: String,
) -> Result<Option<String>, String> {
    let dir = name.parent().map(Path::to_path_buf).unwrap_or_default();
    let id = sources.add(name, text);
    let mut file = ehac_dsl::parse_file(id, &sources.get(id).text).map_err(|d| render(&d, sources))?;
    load_tables(&mut file, &dir)?;
    let model = file.items.iter().rev().find_map(|item| match item {
        Item::Component(c) if c.kind == ComponentKind::Model => Some(c.name.name.clone()),
        _ => None,
    });
    library.add_file_in(file, package).map_err(|d| render(&d, sources))?;
    Ok(model)
}

fn load_tables(file: &mut File, dir: &Path) -> Result<(), String> {
    for item in &mut file.items {
        let Item::Component(c) = item else { continue };
        for element in &mut c.elements {
            let Element::Table(t) = element else { continue };
            let TableData::File { path, span } = &t.data else {
                continue;
            };
            let full = dir.join(path);
            let text = std::fs::read_to_string(&full).map_err(|e| format!("{}: {e}", full.display()))?;
            let rows = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
                .map(|l| {
                    l.split(|c: char| c == ',' || c == ';' || c.is_whitespace())
                        .filter(|c| !c.is_empty())
                        .map(|c| c.trim_matches('"').parse::<f64>().unwrap_or(f64::NAN))
                        .collect::<Vec<f64>>()
                })
                .filter(|row| row.iter().any(|v| v.is_finite()))
                .collect();
            t.data = TableData::Rows { rows, span: *span };
        }
    }
    Ok(())
}

fn library_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), String> {
    for entry in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let path = entry.map_err(|e| e.to_string())?.path();
        if path.is_dir() {
            library_files(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "eham") {
            out.push(path);
        }
    }
    Ok(())
}

/// Compiles `text` stage by stage, reporting `parse`, `flatten`, `alias`,
/// `structure`, `lower` and `total` in seconds and the sizes in between.
pub fn run_text(name: &str, text: &str, lib: Option<&Path>, r: &mut Report) -> Result<(), String> {
    let base = vm_kib("VmHWM");
    let (t_parse, loaded) = time(|| -> Result<(Library, String, SourceMap), String> {
        let mut sources = SourceMap::new();
        let mut library = Library::new();
        for (path, text) in ehac_stdlib::files() {
            let package = ehac_compiler::library::package_of(Path::new(path))?;
            add(
                &mut sources,
                &mut library,
                (PathBuf::from(format!("std/{path}")), &package),
                text.to_string(),
            )?;
        }
        library.set_prelude(ehac_stdlib::packages().into_iter().map(String::from).collect());
        if let Some(dir) = lib {
            let mut files = Vec::new();
            library_files(dir, &mut files)?;
            files.sort();
            for f in files {
                let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
                add(&mut sources, &mut library, (f, ""), text)?;
            }
        }
        let model =
            add(&mut sources, &mut library, (PathBuf::from(name), ""), text.to_string())?.ok_or("no model declared")?;
        Ok((library, model, sources))
    });
    let (library, model, sources) = loaded?;
    r.set("parse", t_parse);
    r.set("rss_kib_after_parse", vm_kib("VmRSS"));
    r.set("hwm_kib_after_parse", vm_kib("VmHWM"));
    let (t_flatten, flat) = time(|| flatten::flatten(&library, &model));
    let flat = flat.map_err(|d| render(&d, &sources))?;
    drop(library); // as `ehac_compiler::compile` does
    r.set("flatten", t_flatten);
    r.set("rss_kib_after_flatten", vm_kib("VmRSS"));
    r.set("hwm_kib_after_flatten", vm_kib("VmHWM"));
    r.set("flat_equations", flat.equations.len());
    r.set("flat_variables", flat.vars.len());
    r.set("parameters", flat.params.len());
    r.set("pool_nodes_flat", flat.pool.len());
    let (t_alias, simplified) = time(|| alias::eliminate(flat));
    r.set("alias", t_alias);
    r.set("rss_kib_after_alias", vm_kib("VmRSS"));
    r.set("hwm_kib_after_alias", vm_kib("VmHWM"));
    r.set("aliases_removed", simplified.removed);
    r.set("equations_after_alias", simplified.flat.equations.len());
    let (t_structure, structured) = time(|| structure::analyze(simplified));
    let structured = structured.map_err(|d| render(&d, &sources))?;
    r.set("structure", t_structure);
    r.set("rss_kib_after_structure", vm_kib("VmRSS"));
    r.set("hwm_kib_after_structure", vm_kib("VmHWM"));
    r.set("explicitly_solved", structured.solved.len());
    r.set("columns", structured.columns.len());
    let (t_lower, compiled) = time(|| lower::lower(structured));
    let compiled = compiled.map_err(|d| render(&d, &sources))?;
    r.set("lower", t_lower);
    r.set("rss_kib_after_lower", vm_kib("VmRSS"));
    r.set("hwm_kib_after_lower", vm_kib("VmHWM"));
    r.set("pool_nodes_final", compiled.pool.len());
    r.set("total", t_parse + t_flatten + t_alias + t_structure + t_lower);
    r.set("hwm_kib", vm_kib("VmHWM"));
    r.set("base_kib", base);
    Ok(())
}
