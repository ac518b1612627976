//! The set of parsed files one compilation can see, indexed by declaration name.
//! The standard library and user libraries are all just files added here.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::{ComponentDecl, DomainDecl, File, FunctionDecl, Item};
use ehac_dsl::{Diagnostic, Diagnostics, Span};

#[derive(Debug, Default)]
pub struct Library {
    domains: Vec<DomainDecl>,
    components: Vec<ComponentDecl>,
    functions: Vec<FunctionDecl>,
    domain_index: HashMap<String, usize>,
    component_index: HashMap<String, usize>,
    function_index: HashMap<String, usize>,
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
                Item::Function(f) => {
                    if let Some(prev) = self.previous(&f.name.name) {
                        diags.push(duplicate(&f.name.name, f.name.span, prev));
                        continue;
                    }
                    self.function_index.insert(f.name.name.clone(), self.functions.len());
                    self.functions.push(f);
                }
            }
        }
        diags.into_result(())
    }

    fn previous(&self, name: &str) -> Option<Span> {
        self.domain(name)
            .map(|d| d.name.span)
            .or_else(|| self.component(name).map(|c| c.name.span))
            .or_else(|| self.function(name).map(|f| f.name.span))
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
                c.contains(&lower) || lower.contains(&c) || within_edits(&c, &lower, 2)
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
