//! The set of parsed files one compilation can see, indexed by declaration name.
//! The standard library and user libraries are all just files added here.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::{ComponentDecl, DomainDecl, File, Item};
use ehac_dsl::{Diagnostic, Diagnostics, Span};

#[derive(Debug, Default)]
pub struct Library {
    domains: Vec<DomainDecl>,
    components: Vec<ComponentDecl>,
    domain_index: HashMap<String, usize>,
    component_index: HashMap<String, usize>,
}

impl Library {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds every declaration of a parsed file; a name declared twice is an error
    /// that points at both declarations.
    pub fn add_file(&mut self, file: File) -> Result<(), Diagnostics> {
        self.add(file, false)
    }

    /// Adds a user's file: its `model`s may shadow library components of the same
    /// name (a test model called `DCMotor` is fine). Components may not: library
    /// components refer to each other by name, and a user's `Resistor` would
    /// silently replace the one inside the library's `DCMotor`.
    pub fn add_user_file(&mut self, file: File) -> Result<(), Diagnostics> {
        self.add(file, true)
    }

    fn add(&mut self, file: File, shadow: bool) -> Result<(), Diagnostics> {
        let mut diags = Diagnostics::new();
        let before = self.components.len();
        for item in file.items {
            match item {
                Item::Domain(d) => {
                    if let Some(prev) = self.previous(&d.name.name) {
                        diags.push(duplicate(&d.name.name, d.name.span, prev));
                        continue;
                    }
                    self.domain_index.insert(d.name.name.clone(), self.domains.len());
                    self.domains.push(d);
                }
                Item::Component(c) => {
                    let earlier = self.component_index.get(&c.name.name).copied();
                    let is_model = c.kind == ehac_dsl::ast::ComponentKind::Model;
                    if shadow && is_model && earlier.is_some_and(|i| i < before) && self.domain(&c.name.name).is_none()
                    {
                        self.component_index.insert(c.name.name.clone(), self.components.len());
                        self.components.push(c);
                        continue;
                    }
                    if let Some(prev) = self.previous(&c.name.name) {
                        diags.push(duplicate(&c.name.name, c.name.span, prev));
                        continue;
                    }
                    self.component_index.insert(c.name.name.clone(), self.components.len());
                    self.components.push(c);
                }
            }
        }
        diags.into_result(())
    }

    fn previous(&self, name: &str) -> Option<Span> {
        self.domain(name)
            .map(|d| d.name.span)
            .or_else(|| self.component(name).map(|c| c.name.span))
    }

    pub fn domain(&self, name: &str) -> Option<&DomainDecl> {
        self.domain_index.get(name).map(|&i| &self.domains[i])
    }

    pub fn component(&self, name: &str) -> Option<&ComponentDecl> {
        self.component_index.get(name).map(|&i| &self.components[i])
    }

    /// Every component in declaration order (shadowed ones included), for
    /// `ehac doc` and library checks.
    pub fn components(&self) -> &[ComponentDecl] {
        &self.components
    }

    pub fn domains(&self) -> &[DomainDecl] {
        &self.domains
    }

    /// Component names close to `name`, for "did you mean" help.
    pub fn similar_components(&self, name: &str) -> Vec<&str> {
        let lower = name.to_lowercase();
        let mut out: Vec<&str> = self
            .components
            .iter()
            .map(|c| c.name.name.as_str())
            .filter(|c| {
                let c = c.to_lowercase();
                c.contains(&lower) || lower.contains(&c) || edit_distance(&c, &lower) <= 2
            })
            .collect();
        out.sort_unstable();
        out.truncate(5);
        out
    }
}

fn duplicate(name: &str, span: Span, previous: Span) -> Diagnostic {
    Diagnostic::error("E0205", format!("`{name}` is declared twice"))
        .at(span, "declared again here")
        .with_label(previous, "first declared here")
}

/// Levenshtein distance, for suggestions only.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
