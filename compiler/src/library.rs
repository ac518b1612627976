//! The set of parsed files one compilation can see: declarations in packages, and
//! names looked up as written in a file.
//!
//! A library directory's subdirectories are packages (`Electrical/`, nested
//! `Electrical/Analog/`); the files directly in it, and the model file itself, are
//! in the root package. A plain name written in a file is found in the file's own
//! package, then among its imports (named ones, then wildcards, where two that
//! offer the name are an error), then in the enclosing packages out to the root,
//! and, for files of the root package, in the prelude: every top-level package of
//! the standard library, as if wildcard-imported, so flat names keep working. A
//! dotted name `A.B.N` starts at a package `A` named by an import or visible from
//! the file's package. Imports are absolute and belong to their file alone (they
//! are not passed on), so lookups cannot go round in a cycle.
//!
//! Codes: `E0205` a name declared twice in a package, `E0250` an unknown package,
//! `E0251` a name missing from its package, `E0252` a name two imports offer,
//! `E0253` an import in conflict with another import or a declaration.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::{ComponentDecl, DomainDecl, File, FunctionDecl, Ident, Import, Item};
use ehac_dsl::{Diagnostic, Diagnostics, FileId, Span};

#[derive(Debug, Default)]
pub struct Library {
    domains: Vec<DomainDecl>,
    components: Vec<ComponentDecl>,
    /// Functions by their own name, whichever package declares them: one
    /// namespace for all (a function in a package is not qualified yet).
    functions: Vec<FunctionDecl>,
    function_index: HashMap<String, usize>,
    /// Packages by qualified name, the root as `""`.
    packages: HashMap<String, Package>,
    /// The package and imports of every file added.
    scopes: HashMap<FileId, Scope>,
    /// Packages wildcard-imported into every file of the root package.
    prelude: Vec<String>,
}

#[derive(Debug, Default)]
struct Package {
    domains: HashMap<String, usize>,
    components: HashMap<String, usize>,
    /// Short names of the subpackages, in the order they appeared.
    subpackages: Vec<String>,
}

#[derive(Debug, Default)]
struct Scope {
    package: String,
    imports: Vec<Import>,
    /// The packages of the wildcard imports, dotted once.
    wildcards: Vec<(String, Span)>,
}

/// The two kinds of declaration a name can be looked up as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Domain,
    Component,
}

impl Kind {
    fn in_package(self, p: &Package, name: &str) -> Option<usize> {
        match self {
            Kind::Domain => p.domains.get(name).copied(),
            Kind::Component => p.components.get(name).copied(),
        }
    }

    fn word(self) -> &'static str {
        match self {
            Kind::Domain => "domain",
            Kind::Component => "component",
        }
    }
}

/// What looking up a name found.
pub enum Found<'l, T> {
    Decl(&'l T),
    /// Nothing of that name is visible (the caller says so, with suggestions).
    Missing,
    /// The name is wrong in a way that is best told here: an unknown package, a
    /// name two imports offer.
    Error(Diagnostic),
}

/// The package of a library file at `relative` (to its library directory): its
/// directories, dotted. A directory whose name is not a name is refused.
pub fn package_of(relative: &std::path::Path) -> Result<String, String> {
    let mut parts = Vec::new();
    if let Some(dir) = relative.parent() {
        for part in dir.components() {
            let name = part.as_os_str().to_string_lossy();
            if !is_name(&name) {
                return Err(format!("directory `{name}` is not a package name"));
            }
            parts.push(name.into_owned());
        }
    }
    Ok(parts.join("."))
}

fn is_name(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// `package.name`, or `name` in the root.
fn qualify(package: &str, name: &str) -> String {
    if package.is_empty() {
        name.to_string()
    } else {
        [package, ".", name].concat()
    }
}

/// The package enclosing `package`; `None` for the root.
fn parent(package: &str) -> Option<&str> {
    if package.is_empty() {
        None
    } else {
        Some(package.rfind('.').map_or("", |i| &package[..i]))
    }
}

impl Library {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds every declaration of a file of the root package (a model file, a file
    /// directly in a library directory).
    pub fn add_file(&mut self, file: File) -> Result<(), Diagnostics> {
        self.add_file_in(file, "")
    }

    /// Adds every declaration of a file of `package` (dotted, `""` the root); a
    /// name declared twice in one package is an error that points at both.
    pub fn add_file_in(&mut self, file: File, package: &str) -> Result<(), Diagnostics> {
        self.declare_package(package);
        let mut diags = Diagnostics::new();
        let mut source = None;
        for item in file.items {
            let (name, span) = match &item {
                Item::Domain(d) => (d.name.name.clone(), d.name.span),
                Item::Component(c) => (c.name.name.clone(), c.name.span),
                Item::Function(f) => (f.name.name.clone(), f.name.span),
            };
            source = Some(span.file);
            if let Item::Function(f) = item {
                match self.function(&name) {
                    Some(prev) => diags.push(duplicate(&name, span, prev.name.span)),
                    None => {
                        self.function_index.insert(name, self.functions.len());
                        self.functions.push(f);
                    }
                }
                continue;
            }
            if let Some(prev) = self.previous(package, &name) {
                diags.push(duplicate(&name, span, prev));
                continue;
            }
            let p = self.packages.get_mut(package).expect("declared above");
            match item {
                Item::Domain(d) => {
                    p.domains.insert(name, self.domains.len());
                    self.domains.push(d);
                }
                Item::Component(c) => {
                    p.components.insert(name, self.components.len());
                    self.components.push(c);
                }
                Item::Function(_) => unreachable!("declared above"),
            }
        }
        let source = source.or_else(|| file.imports.first().map(|i| i.span.file));
        if let Some(id) = source {
            let wildcards = file
                .imports
                .iter()
                .filter(|i| i.wildcard)
                .map(|i| (i.path.dotted(), i.span))
                .collect();
            self.scopes.insert(
                id,
                Scope {
                    package: package.to_string(),
                    imports: file.imports,
                    wildcards,
                },
            );
        }
        diags.into_result(())
    }

    /// Every function in declaration order, for `ehac doc`.
    pub fn functions(&self) -> &[FunctionDecl] {
        &self.functions
    }

    pub fn function(&self, name: &str) -> Option<&FunctionDecl> {
        self.function_index.get(name).map(|&i| &self.functions[i])
    }

    /// Function names close to `name`, for "did you mean" help.
    pub fn similar_functions(&self, name: &str) -> Vec<&str> {
        let mut out: Vec<&str> = self
            .functions
            .iter()
            .map(|f| f.name.name.as_str())
            .filter(|f| within_edits(f, name, 2))
            .collect();
        out.sort_unstable();
        out.truncate(5);
        out
    }

    /// The packages whose declarations files of the root package see without an
    /// import (the standard library's top-level packages).
    pub fn set_prelude(&mut self, packages: Vec<String>) {
        self.prelude = packages;
    }

    /// `package` and the packages enclosing it, each listed in its parent.
    fn declare_package(&mut self, package: &str) {
        if self.packages.contains_key(package) {
            return;
        }
        self.packages.insert(package.to_string(), Package::default());
        if let Some(up) = parent(package) {
            self.declare_package(up);
            let short = package.rsplit('.').next().unwrap_or(package).to_string();
            self.packages
                .get_mut(up)
                .expect("declared above")
                .subpackages
                .push(short);
        }
    }

    fn previous(&self, package: &str, name: &str) -> Option<Span> {
        let p = self.packages.get(package)?;
        p.domains
            .get(name)
            .map(|&i| self.domains[i].name.span)
            .or_else(|| p.components.get(name).map(|&i| self.components[i].name.span))
    }

    /// The domain of qualified name `name` (`Electrical.Electrical`; `Ground` in the root).
    pub fn domain(&self, name: &str) -> Option<&DomainDecl> {
        let (package, short) = name.rsplit_once('.').unwrap_or(("", name));
        Kind::Domain
            .in_package(self.packages.get(package)?, short)
            .map(|i| &self.domains[i])
    }

    /// The component of qualified name `name` (`Electrical.Resistor`; a model of the
    /// root package by its name alone).
    pub fn component(&self, name: &str) -> Option<&ComponentDecl> {
        let (package, short) = name.rsplit_once('.').unwrap_or(("", name));
        Kind::Component
            .in_package(self.packages.get(package)?, short)
            .map(|i| &self.components[i])
    }

    /// The component `name` as written (in the file of its span; see the module doc).
    pub fn find_component(&self, name: &Ident) -> Found<'_, ComponentDecl> {
        match self.find(name.span.file, name, Kind::Component) {
            Ok(Some(i)) => Found::Decl(&self.components[i]),
            Ok(None) => Found::Missing,
            Err(d) => Found::Error(d),
        }
    }

    /// The domain `name` as written (in the file of its span).
    pub fn find_domain(&self, name: &Ident) -> Found<'_, DomainDecl> {
        match self.find(name.span.file, name, Kind::Domain) {
            Ok(Some(i)) => Found::Decl(&self.domains[i]),
            Ok(None) => Found::Missing,
            Err(d) => Found::Error(d),
        }
    }

    /// The qualified name of a component of this library: `Electrical.Resistor`.
    pub fn qualified(&self, c: &ComponentDecl) -> String {
        let package = self.scopes.get(&c.name.span.file).map_or("", |s| s.package.as_str());
        qualify(package, &c.name.name)
    }

    fn find(&self, from: FileId, name: &Ident, kind: Kind) -> Result<Option<usize>, Diagnostic> {
        let empty = Scope::default();
        let scope = self.scopes.get(&from).unwrap_or(&empty);
        if name.name.contains('.') {
            return self.find_qualified(scope, name, kind).map(Some);
        }
        let n = name.name.as_str();
        let in_package = |package: &str| self.packages.get(package).and_then(|p| kind.in_package(p, n));
        if let Some(i) = in_package(&scope.package) {
            return Ok(Some(i));
        }
        for import in &scope.imports {
            if import.name().is_some_and(|i| i.name == n) {
                let target = import.path.dotted();
                let (package, short) = target.rsplit_once('.').unwrap_or(("", &target));
                // A bad import was reported by `check_imports`; one of the other kind
                // leaves the name to the rest of the scope.
                if let Some(i) = self.packages.get(package).and_then(|p| kind.in_package(p, short)) {
                    return Ok(Some(i));
                }
            }
        }
        let wildcards = scope.wildcards.iter().map(|(p, s)| (p.as_str(), Some(*s)));
        if let Some(i) = self.unique(wildcards, n, name.span, kind)? {
            return Ok(Some(i));
        }
        let mut up = parent(&scope.package);
        while let Some(package) = up {
            if let Some(i) = in_package(package) {
                return Ok(Some(i));
            }
            up = parent(package);
        }
        if scope.package.is_empty() {
            return self.unique(self.prelude.iter().map(|p| (p.as_str(), None)), n, name.span, kind);
        }
        Ok(None)
    }

    /// The one declaration `name` among the packages `offers` (each with its
    /// import's span, `None` for the prelude); two are an error naming both.
    fn unique<'p>(
        &self,
        offers: impl Iterator<Item = (&'p str, Option<Span>)>,
        name: &str,
        at: Span,
        kind: Kind,
    ) -> Result<Option<usize>, Diagnostic> {
        let mut found: Option<(usize, &str, Option<Span>)> = None;
        for (package, span) in offers {
            let Some(i) = self.packages.get(package).and_then(|p| kind.in_package(p, name)) else {
                continue;
            };
            match &found {
                Some((j, _, _)) if *j == i => {}
                Some((_, first, first_span)) => {
                    let mut d = Diagnostic::error(
                        "E0252",
                        format!("`{name}` is ambiguous: both `{first}` and `{package}` declare it"),
                    )
                    .at(at, "used here")
                    .with_help(format!("write `{first}.{name}` or `{package}.{name}`"));
                    for s in [first_span, &span].into_iter().flatten() {
                        d = d.with_label(*s, "imported here");
                    }
                    return Err(d);
                }
                None => found = Some((i, package, span)),
            }
        }
        Ok(found.map(|f| f.0))
    }

    /// `A.B.N`: `A` a package named by an import or visible from the file's
    /// package, `B` a package in it, `N` a declaration of `B`.
    fn find_qualified(&self, scope: &Scope, name: &Ident, kind: Kind) -> Result<usize, Diagnostic> {
        let parts: Vec<&str> = name.name.split('.').collect();
        let first = parts[0];
        let imported = scope.imports.iter().find_map(|i| {
            let target = i.path.dotted();
            (i.name().is_some_and(|n| n.name == first) && self.packages.contains_key(&target)).then_some(target)
        });
        let lexical = || {
            let mut at = Some(scope.package.as_str());
            while let Some(package) = at {
                let candidate = qualify(package, first);
                if self.packages.contains_key(&candidate) {
                    return Some(candidate);
                }
                at = parent(package);
            }
            None
        };
        let Some(mut package) = imported.or_else(lexical) else {
            return Err(self.unknown_package(first, "", part_span(name, 0)));
        };
        for (k, part) in parts.iter().enumerate().skip(1) {
            let last = k + 1 == parts.len();
            let p = &self.packages[&package];
            if last {
                if let Some(i) = kind.in_package(p, part) {
                    return Ok(i);
                }
                return Err(self.missing_in(&package, part, kind, part_span(name, k)));
            }
            let next = qualify(&package, part);
            if !self.packages.contains_key(&next) {
                return Err(self.unknown_package(part, &package, part_span(name, k)));
            }
            package = next;
        }
        unreachable!("a dotted name has a last part")
    }

    fn unknown_package(&self, name: &str, within: &str, span: Span) -> Diagnostic {
        let (message, subs) = match self.packages.get(within) {
            Some(p) if !within.is_empty() => (format!("package `{within}` has no package `{name}`"), &p.subpackages),
            Some(p) => (format!("unknown package `{name}`"), &p.subpackages),
            None => (format!("unknown package `{name}`"), &Vec::new()),
        };
        let d = Diagnostic::error("E0250", message).at(span, "no such package");
        match similar(subs.iter().map(String::as_str), name).as_slice() {
            [] => d.with_help(format!("packages: {}", subs.join(", "))),
            close => d.with_help(format!("did you mean {}?", close.join(", "))),
        }
    }

    fn missing_in(&self, package: &str, name: &str, kind: Kind, span: Span) -> Diagnostic {
        let p = &self.packages[package];
        let names = match kind {
            Kind::Domain => p.domains.keys(),
            Kind::Component => p.components.keys(),
        };
        let d = Diagnostic::error("E0251", format!("package `{package}` has no {} `{name}`", kind.word()))
            .at(span, "not in this package");
        match similar(names.map(String::as_str), name).as_slice() {
            [] => d,
            close => d.with_help(format!("did you mean {}?", close.join(", "))),
        }
    }

    /// Every import of every file, checked: each names a package or a declaration,
    /// no two of a file bring in the same name, and none brings in a name its
    /// file's package declares.
    pub fn check_imports(&self) -> Diagnostics {
        let mut diags = Diagnostics::new();
        let mut files: Vec<(&FileId, &Scope)> = self.scopes.iter().collect();
        files.sort_by_key(|(id, _)| **id);
        for (_, scope) in files {
            let mut named: Vec<&Ident> = Vec::new();
            for import in &scope.imports {
                if let Err(d) = self.check_import(import) {
                    diags.push(d);
                    continue;
                }
                let Some(name) = import.name() else { continue };
                if let Some(prev) = named.iter().find(|n| n.name == name.name) {
                    diags.push(
                        Diagnostic::error("E0253", format!("`{}` is imported twice", name.name))
                            .at(name.span, "imported again here")
                            .with_label(prev.span, "first imported here"),
                    );
                } else if let Some(decl) = self.previous(&scope.package, &name.name) {
                    diags.push(
                        Diagnostic::error(
                            "E0253",
                            format!("`{}` is imported and also declared in this package", name.name),
                        )
                        .at(name.span, "imported here")
                        .with_label(decl, "declared here")
                        .with_help("rename one of them, or import under another name: `import Other = ...`"),
                    );
                }
                named.push(name);
            }
        }
        diags
    }

    fn check_import(&self, import: &Import) -> Result<(), Diagnostic> {
        let parts = &import.path.parts;
        let mut package = String::new();
        for (k, part) in parts.iter().enumerate() {
            let next = qualify(&package, &part.name);
            let last = k + 1 == parts.len();
            if self.packages.contains_key(&next) {
                package = next;
                continue;
            }
            if last && !import.wildcard && !package.is_empty() {
                if self.previous(&package, &part.name).is_some() {
                    return Ok(());
                }
                let p = &self.packages[&package];
                let names = p.domains.keys().chain(p.components.keys()).chain(&p.subpackages);
                let d = Diagnostic::error("E0251", format!("package `{package}` has no `{}`", part.name))
                    .at(part.span, "not in this package");
                return Err(match similar(names.map(String::as_str), &part.name).as_slice() {
                    [] => d,
                    close => d.with_help(format!("did you mean {}?", close.join(", "))),
                });
            }
            return Err(self.unknown_package(&part.name, &package, part.span));
        }
        Ok(())
    }

    /// Every component in the order added, for `ehac doc` and library checks.
    pub fn components(&self) -> &[ComponentDecl] {
        &self.components
    }

    pub fn domains(&self) -> &[DomainDecl] {
        &self.domains
    }

    /// Qualified names of the components whose names are close to `name`, for
    /// "did you mean" help.
    pub fn similar_components(&self, name: &str) -> Vec<String> {
        let short = name.rsplit('.').next().unwrap_or(name);
        let mut out: Vec<String> = self
            .components
            .iter()
            .filter(|c| !similar(std::iter::once(c.name.name.as_str()), short).is_empty())
            .map(|c| self.qualified(c))
            .collect();
        out.sort_unstable();
        out.truncate(5);
        out
    }
}

/// The span of part `k` of a dotted name written as one identifier.
fn part_span(name: &Ident, k: usize) -> Span {
    let mut start = name.span.start as usize;
    for part in name.name.split('.').take(k) {
        start += part.len() + 1;
    }
    let len = name.name.split('.').nth(k).map_or(0, str::len);
    Span::new(name.span.file, start, start + len)
}

/// The names among `names` close to `name` (containing it, contained in it, or
/// two edits away), sorted, at most five.
fn similar<'n>(names: impl Iterator<Item = &'n str>, name: &str) -> Vec<&'n str> {
    let lower = name.to_lowercase();
    let mut out: Vec<&str> = names
        .filter(|c| {
            let c = c.to_lowercase();
            c.contains(&lower) || lower.contains(&c) || within_edits(&c, &lower, 2)
        })
        .collect();
    out.sort_unstable();
    out.dedup();
    out.truncate(5);
    out
}

fn duplicate(name: &str, span: Span, previous: Span) -> Diagnostic {
    Diagnostic::error("E0205", format!("`{name}` is declared twice"))
        .at(span, "declared again here")
        .with_label(previous, "first declared here")
}

/// Whether `a` and `b` are at most `max` single-character edits apart (Levenshtein),
/// for suggestions only. Only the band of cells within `max` of the diagonal is
/// computed, so two names of a million characters cost a few million steps, not
/// 10^12.
pub fn within_edits(a: &str, b: &str, max: usize) -> bool {
    // A character is 1 to 4 bytes: names whose byte lengths differ this much
    // differ in more than `max` characters, and are rejected without reading them.
    let (short, long) = (a.len().min(b.len()), a.len().max(b.len()));
    if long > 4 * (short + max) {
        return false;
    }
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    if a.len().abs_diff(b.len()) > max {
        return false;
    }
    // Distances past `max` are all `far`; cells outside the band are never
    // written after the first row, and stay `far`.
    let far = max + 1;
    let mut prev: Vec<usize> = (0..=b.len()).map(|j| j.min(far)).collect();
    let mut cur = vec![far; b.len() + 1];
    for i in 1..=a.len() {
        let lo = i.saturating_sub(max).max(1);
        let hi = (i + max).min(b.len());
        cur[lo - 1] = if lo == 1 { i.min(far) } else { far };
        for j in lo..=hi {
            let substitute = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = substitute.min(cur[j - 1] + 1).min(prev[j] + 1).min(far);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()] <= max
}

#[cfg(test)]
mod tests {
    use super::within_edits;

    /// Full Levenshtein, the reference for the banded one.
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut diag = row[0];
            row[0] = i + 1;
            for (j, &cb) in b.iter().enumerate() {
                let up = row[j + 1];
                row[j + 1] = (diag + usize::from(ca != cb)).min(row[j] + 1).min(up + 1);
                diag = up;
            }
        }
        row[b.len()]
    }

    #[test]
    fn the_band_agrees_with_the_full_distance() {
        let words = [
            "",
            "a",
            "ab",
            "ba",
            "abc",
            "Resistor",
            "Resistr",
            "Rsistor",
            "Capacitor",
            "Capacitr",
            "xyz",
            "Ground",
            "gnd",
            "kitten",
            "sitting",
        ];
        for a in words {
            for b in words {
                for max in 0..4 {
                    assert_eq!(within_edits(a, b, max), distance(a, b) <= max, "{a:?} {b:?} {max}");
                }
            }
        }
    }

    #[test]
    fn long_names_cost_linear_time() {
        let a = "x".repeat(1_000_000);
        let b = format!("{}y", &a[1..]);
        assert!(within_edits(&a, &b, 2));
        assert!(!within_edits(&a, &"y".repeat(1_000_000), 2));
    }
}
