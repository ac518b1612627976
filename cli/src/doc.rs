//! `ehac doc`: the functions and components of the loaded libraries with their nodes, signal
//! ports and parameters (inherited ones included) and its documented equations,
//! as Markdown.

use std::fmt::Write;

use ehac_compiler::Library;
use ehac_dsl::ast::{ComponentDecl, Element, FunctionDecl, TypeRef};
use ehac_dsl::SourceMap;

/// Markdown for every component whose name contains `filter` (all when empty).
pub fn render(library: &Library, sources: &SourceMap, filter: &str) -> String {
    let mut out = String::new();
    let mut current_file = None;
    for f in library.functions().iter().filter(|f| f.name.name.contains(filter)) {
        let file = sources.get(f.name.span.file).name.display().to_string();
        if current_file.as_deref() != Some(file.as_str()) {
            let _ = writeln!(out, "\n## {file}\n");
            current_file = Some(file);
        }
        function(f, &mut out);
    }
    for c in library.components().iter().filter(|c| c.name.name.contains(filter)) {
        let file = sources.get(c.name.span.file).name.display().to_string();
        if current_file.as_deref() != Some(file.as_str()) {
            let qualified = library.qualified(c);
            match qualified.rsplit_once('.') {
                Some((package, _)) => {
                    let _ = writeln!(out, "\n## {file} (package `{package}`)\n");
                }
                None => {
                    let _ = writeln!(out, "\n## {file}\n");
                }
            }
            current_file = Some(file);
        }
        component(library, sources, c, &mut out);
    }
    out
}

/// A function's signature: its inputs and outputs with their types.
fn function(f: &FunctionDecl, out: &mut String) {
    let _ = writeln!(out, "### `{}` (function)\n", f.name.name);
    if let Some(doc) = &f.doc {
        let _ = writeln!(out, "{doc}\n");
    }
    for (kind, list) in [("input", &f.inputs), ("output", &f.outputs)] {
        for v in list {
            let ty = v.ty.as_ref().map_or("any unit".to_string(), |t| type_text(Some(t)));
            let doc = v.doc.as_deref().map(|d| format!(" — {d}")).unwrap_or_default();
            let _ = writeln!(out, "- {kind} `{}`: {ty}{doc}", v.name.name);
        }
    }
    out.push('\n');
}

fn type_text(ty: Option<&TypeRef>) -> String {
    match ty {
        None => "Real".into(),
        Some(TypeRef::Quantity(q)) => q.name.clone(),
        Some(TypeRef::Unit(u)) => format!("[{}]", u.text),
    }
}

/// Elements along the `extends` chain, bases first.
fn elements<'a>(library: &'a Library, c: &'a ComponentDecl, depth: usize, out: &mut Vec<&'a Element>) {
    if depth > 16 {
        return;
    }
    for e in &c.extends {
        if let ehac_compiler::library::Found::Decl(base) = library.find_component(&e.base) {
            elements(library, base, depth + 1, out);
        }
    }
    out.extend(c.elements.iter());
}

fn component(library: &Library, sources: &SourceMap, c: &ComponentDecl, out: &mut String) {
    let kind = match c.kind {
        ehac_dsl::ast::ComponentKind::Model => "model",
        ehac_dsl::ast::ComponentKind::Component => "component",
    };
    let _ = writeln!(out, "### `{}` ({kind})\n", c.name.name);
    if let Some(doc) = &c.doc {
        let _ = writeln!(out, "{doc}\n");
    }
    let mut all = Vec::new();
    elements(library, c, 0, &mut all);
    let doc = |d: &Option<String>| d.as_deref().map(|d| format!(" — {d}")).unwrap_or_default();
    for &e in &all {
        let (e, size) = match e {
            Element::Array(a) => (
                &*a.element,
                format!(" (an array of `{}`)", sources.snippet(a.size.span)),
            ),
            e => (e, String::new()),
        };
        let line = match e {
            Element::Node(n) => format!("- node `{}`: {}{}", n.name.name, n.domain.name, doc(&n.doc)),
            Element::Port(p) => {
                let dir = if p.direction == ehac_dsl::ast::Direction::Input {
                    "input"
                } else {
                    "output"
                };
                format!("- {dir} `{}`: {}{}", p.name.name, type_text(p.ty.as_ref()), doc(&p.doc))
            }
            Element::Parameter(p) => {
                let default = p
                    .default
                    .as_ref()
                    .map(|d| format!(" = `{}`", sources.snippet(d.span)))
                    .unwrap_or_default();
                let kind = if p.structural {
                    "structural parameter"
                } else {
                    "parameter"
                };
                format!(
                    "- {kind} `{}`: {}{default}{}",
                    p.name.name,
                    type_text(p.ty.as_ref()),
                    doc(&p.doc)
                )
            }
            Element::Table(t) => format!("- table `{}`{}", t.name.name, doc(&t.doc)),
            Element::Instance(i) => {
                let kind = if i.replaceable { "replaceable part" } else { "part" };
                let condition = i
                    .condition
                    .as_ref()
                    .map(|c| format!(" if `{}`", sources.snippet(c.span)))
                    .unwrap_or_default();
                format!(
                    "- {kind} `{}`: {}{condition}{}",
                    i.name.name,
                    i.component.name,
                    doc(&i.doc)
                )
            }
            Element::Variable(_) | Element::Array(_) => continue,
        };
        let _ = writeln!(out, "{line}{size}");
    }
    // Equations with a doc string, as written: the laws a component states.
    for eq in c.equations.iter().filter(|eq| eq.doc.is_some()) {
        if let ehac_dsl::ast::EquationKind::Simple { lhs, rhs } = &eq.kind {
            let text = sources.snippet(lhs.span.to(rhs.span));
            let _ = writeln!(out, "- equation `{text}`{}", doc(&eq.doc));
        }
    }
    out.push('\n');
}
