//! Instantiation and flattening: walks the component tree of a model, applies
//! modifiers and `extends`, resolves every name, checks every dimension, turns
//! `connect` statements into equations and checks the equation count per component.
//!
//! Two passes: the first creates every parameter, variable and node of the tree, so
//! that the second can lower expressions that refer to anything in scope, declared
//! before or after.
//!
//! One `Flattener` carries the state of both passes; its methods are spread over a
//! module per stage:
//! - `instantiate`: the instance tree, its census and `extends`;
//! - `conditions`: the conditions of conditional parts, from structural parameters;
//! - `variants`: replaceable parts and the components that redeclare them;
//! - `modifiers`: modifiers and attributes on their way down the tree, and the
//!   deferred jobs (parameter bindings, `start`/`fixed`/`nominal`, equations) of the
//!   second pass;
//! - `resolve`: names looked up in the instance tree;
//! - `dimensions`: expressions lowered with their dimensions inferred and checked;
//! - `equations`: equations, `when` statements, `assert`s and the experiment section;
//! - `functions`: calls of user functions, inlined;
//! - `builtins`: `initial()`, the integer functions held between events, `sign`
//!   with events and `der` of an expression;
//! - `connect`: connection sets turned into equations;
//! - `balance`: equations counted against unknowns, per component;
//! - `arrays`: array declarations, subscripts, array equations, reductions and
//!   `for` loops, expanded element by element.

mod arrays;
mod balance;
mod builtins;
mod conditions;
mod connect;
mod dimensions;
mod equations;
mod functions;
mod instantiate;
mod modifiers;
mod resolve;
mod variants;

use std::sync::Arc;

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use ehac_dsl::ast::{ComponentDecl, Connect, DomainDecl, Expr, ExprKind};
use ehac_dsl::units::Dim;
use ehac_dsl::{Diagnostic, Diagnostics, Span};

use crate::expr::{ExprId, ExprPool, ParamId, RelationId, VarId};
use crate::flat::{FlatAssert, FlatEquation, FlatModel, FlatNode, FlatParam, FlatVar, FlatWhen};
use crate::library::Library;

pub(crate) use connect::UnionFind;
use instantiate::Census;
use modifiers::Job;
use resolve::Members;

/// Flattens the component or model `name` of `library`.
pub fn flatten(library: &Library, name: &str) -> Result<FlatModel, Diagnostics> {
    flatten_with(library, name, &[])
}

/// Flattens `name` with the structural parameters named in `structural` (full
/// names, `N` or `line.N`) given new values in SI units: the model as if its
/// text said so, compiled again (`ehac run --param N=1000`).
pub fn flatten_with(library: &Library, name: &str, structural: &[(String, f64)]) -> Result<FlatModel, Diagnostics> {
    let Some(decl) = library.component(name) else {
        let mut d = Diagnostic::error("E0202", format!("no model or component named `{name}`"));
        let similar = library.similar_components(name);
        if !similar.is_empty() {
            d = d.with_help(format!("similar names: {}", similar.join(", ")));
        }
        return Err(d.into());
    };
    // Each value as a number and as a Boolean (0 is false): a Boolean structural
    // parameter (the flag of a conditional part) takes the second.
    let overrides: Vec<(String, [Expr; 2])> = structural
        .iter()
        .map(|(name, value)| {
            let span = decl.name.span;
            let number = ExprKind::Number {
                value: *value,
                unit: None,
            };
            let boolean = ExprKind::Bool(*value != 0.0);
            (
                name.clone(),
                [Expr { kind: number, span }, Expr { kind: boolean, span }],
            )
        })
        .collect();
    let census = Census::of(library, decl, &mut HashMap::default(), &mut Vec::new());
    let limit = max_instances();
    if census.instances > limit {
        return Err(Diagnostic::error(
            "E0230",
            format!(
                "`{name}` has {} component instances, more than the limit of {limit}",
                census.instances
            ),
        )
        .at(decl.name.span, "the instance tree of this component")
        .with_note("the count multiplies the subcomponents of every level of nesting")
        .with_help(format!("set {MAX_INSTANCES_VAR} to raise the limit"))
        .into());
    }
    let mut f = Flattener::new(library, &overrides);
    f.reserve(census);
    let top = f.instantiate(decl, String::new(), None, decl.name.span, Vec::new());
    f.unused_overrides();
    f.run_jobs();
    f.connect_all();
    let experiment = f.experiment(decl, top);
    f.finish_initial();
    f.check_balance(top);
    let (inputs, outputs) = f.interface(top);
    let nodes: Vec<FlatNode> = f
        .nodes
        .iter()
        .map(|n| FlatNode {
            across: n.across.clone(),
            span: f.top_level_span(n.owner).unwrap_or(n.span),
        })
        .collect();
    let Flattener {
        pool,
        vars,
        params,
        equations,
        initial_equations,
        whens,
        asserts,
        initial_flag,
        relation_spans,
        diags,
        ..
    } = f;
    diags.into_result(FlatModel {
        name: name.to_string(),
        pool,
        vars,
        params,
        equations,
        initial_equations,
        whens,
        asserts,
        initial_flag,
        relation_spans,
        nodes,
        experiment,
        inputs,
        outputs,
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct InstId(u32);

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct NodeId(u32);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Local,
    Input,
    Output,
}

#[derive(Clone, Copy, Debug)]
enum Member {
    Param(ParamId),
    Var(VarId, Role),
    Node(NodeId),
    Instance(InstId),
    /// An element whose declaration failed (already reported): references to it
    /// stay silent instead of repeating the error.
    Broken,
    /// A lookup table, called like a function.
    Table(usize),
    /// An array: its elements are `Flattener::arrays[i]`.
    Array(u32),
    /// A conditional part whose condition (its span here) is false.
    Absent(Span),
}

/// A table as a function: its pool table and the dimensions of inputs and output.
struct TableFn {
    table: u32,
    inputs: Vec<Dim>,
    output: Dim,
}

struct Instance<'a> {
    /// Dotted path with a trailing dot (`"motor.r."`), empty for the top.
    prefix: String,
    /// The path without the dot, as its equations name their origin.
    origin: Arc<str>,
    decl: &'a ComponentDecl,
    parent: Option<InstId>,
    span: Span,
    members: Members<'a>,
    equations: usize,
}

struct NodeInst<'a> {
    owner: InstId,
    across: Vec<VarId>,
    through: Vec<VarId>,
    domain: &'a DomainDecl,
    span: Span,
}

/// The type of a lowered expression: a number of a dimension (`None`: a bare
/// literal that takes the dimension its context needs) or a boolean.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Ty {
    Num(Option<Dim>),
    Bool,
}

/// What an expression may refer to where it is lowered.
#[derive(Clone, Copy)]
struct Ctx {
    params_only: bool,
    no_event: bool,
}

/// The state of flattening one model: the flat arrays being filled, the instance
/// tree, the work left for the second pass and the diagnostics so far.
struct Flattener<'a> {
    library: &'a Library,
    pool: ExprPool,
    vars: Vec<FlatVar>,
    params: Vec<FlatParam>,
    equations: Vec<FlatEquation>,
    initial_equations: Vec<FlatEquation>,
    whens: Vec<FlatWhen>,
    asserts: Vec<FlatAssert>,
    /// What `initial()` reads, created where it is first used.
    initial_flag: Option<VarId>,
    /// The held value of each jumping function's argument (`floor(u)` by `u`).
    held: HashMap<ExprId, ExprId>,
    /// The user-function calls being inlined, innermost last.
    frames: Vec<functions::Frame<'a>>,
    /// Variables assigned in `when` clauses: each counts as one equation.
    when_assigned: Vec<bool>,
    relation_spans: Vec<(RelationId, Span)>,
    instances: Vec<Instance<'a>>,
    nodes: Vec<NodeInst<'a>>,
    table_fns: Vec<TableFn>,
    unconnected_inputs: Vec<VarId>,
    /// Tables already built, by declaration, shared by every instance.
    table_by_span: HashMap<Span, usize>,
    jobs: Vec<Job<'a>>,
    /// Each `connect` with its scope and the loop variables' values it is read
    /// with (an index into `binding_sets`; 0 for none).
    connects: Vec<(&'a Connect, InstId, u32)>,
    binding_sets: Vec<Vec<(&'a str, i64)>>,
    /// The elements of every array member.
    arrays: Vec<Vec<Member>>,
    /// The values of the enclosing `for` loops' variables, innermost last.
    bindings: Vec<(&'a str, i64)>,
    /// Array elements declared and loop bodies run so far, in all: bounded by
    /// ten times the instance limit, so that nested arrays and loops cannot
    /// multiply beyond it.
    expanded: usize,
    /// In an array equation or reduction: the element being lowered and the
    /// number of elements, which every unsubscripted array stands for.
    element: Option<(usize, usize)>,
    /// The element of an array being declared (from 0) and the array's size:
    /// its values are lowered for that element (`{1, 2, 3}` gives element k its
    /// k-th value, an array parameter its k-th element).
    declaring: Option<(usize, usize)>,
    /// Where each structural parameter's value comes from (its text's, or one set
    /// from outside), and the values evaluated so far (for array sizes and loop
    /// bounds; the conditions of conditional parts read the sources too).
    structural_sources: HashMap<ParamId, (&'a Expr, InstId)>,
    structural_values: HashMap<ParamId, f64>,
    /// Structural parameters set from outside, by full name, and whether each was found.
    overrides: &'a [(String, [Expr; 2])],
    overrides_used: Vec<bool>,
    diags: Diagnostics,
    /// Code, primary span and message of every error collected, to report each once.
    reported: HashSet<(&'static str, Option<Span>, String)>,
    /// Redeclares waiting for their part: by the instance and part name they
    /// replace, with the instance they are written in.
    redeclares: HashMap<(InstId, &'a str), (&'a ehac_dsl::ast::Redeclare, InstId)>,
}

/// The most component instances a model may have; [`MAX_INSTANCES_VAR`] overrides it.
/// A 100 000-stage ladder has 300 000; ten levels of ten subcomponents each, written
/// in 1.5 kB, would have 10^10 and never finish.
pub const MAX_INSTANCES: usize = 10_000_000;

/// Environment variable that overrides [`MAX_INSTANCES`].
pub const MAX_INSTANCES_VAR: &str = "EHAC_MAX_INSTANCES";

fn max_instances() -> usize {
    std::env::var(MAX_INSTANCES_VAR)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(MAX_INSTANCES)
}

impl<'a> Flattener<'a> {
    fn new(library: &'a Library, overrides: &'a [(String, [Expr; 2])]) -> Self {
        Flattener {
            library,
            pool: ExprPool::new(),
            vars: Vec::new(),
            params: Vec::new(),
            equations: Vec::new(),
            initial_equations: Vec::new(),
            whens: Vec::new(),
            asserts: Vec::new(),
            initial_flag: None,
            held: HashMap::default(),
            frames: Vec::new(),
            when_assigned: Vec::new(),
            relation_spans: Vec::new(),
            instances: Vec::new(),
            nodes: Vec::new(),
            table_fns: Vec::new(),
            unconnected_inputs: Vec::new(),
            table_by_span: HashMap::default(),
            jobs: Vec::new(),
            connects: Vec::new(),
            binding_sets: vec![Vec::new()],
            arrays: Vec::new(),
            bindings: Vec::new(),
            expanded: 0,
            element: None,
            declaring: None,
            structural_sources: HashMap::default(),
            structural_values: HashMap::default(),
            overrides,
            overrides_used: vec![false; overrides.len()],
            diags: Diagnostics::new(),
            reported: HashSet::default(),
            redeclares: HashMap::default(),
        }
    }

    /// An override for the structural parameter named `full`, marked used.
    fn structural_override(&mut self, full: &str, boolean: bool) -> Option<&'a Expr> {
        let i = self.overrides.iter().position(|(name, _)| name == full)?;
        self.overrides_used[i] = true;
        Some(&self.overrides[i].1[usize::from(boolean)])
    }

    /// Reports structural overrides that named no structural parameter.
    fn unused_overrides(&mut self) {
        for (i, (name, _)) in self.overrides.iter().enumerate() {
            if !self.overrides_used[i] {
                self.report(Diagnostic::error(
                    "E0602",
                    format!("the model has no structural parameter `{name}`"),
                ));
            }
        }
    }

    /// Where the part of the model's own text that contains `inst` is declared
    /// (`motor = DCMotor()` for `motor.r`); `None` for the top.
    fn top_level_span(&self, mut inst: InstId) -> Option<Span> {
        loop {
            let i = self.inst(inst);
            match i.parent {
                Some(p) if self.inst(p).parent.is_none() => return Some(i.span),
                Some(p) => inst = p,
                None => return None,
            }
        }
    }

    fn inst(&self, id: InstId) -> &Instance<'a> {
        &self.instances[id.0 as usize]
    }

    /// The top instance's own inputs and outputs, in declaration order.
    fn interface(&self, top: InstId) -> (Vec<VarId>, Vec<VarId>) {
        let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
        for (_, member) in self.inst(top).members.iter() {
            match member {
                Member::Var(v, Role::Input) => inputs.push(v),
                Member::Var(v, Role::Output) => outputs.push(v),
                _ => {}
            }
        }
        (inputs, outputs)
    }

    fn inst_mut(&mut self, id: InstId) -> &mut Instance<'a> {
        &mut self.instances[id.0 as usize]
    }

    /// Display name of an instance for messages: its path, or the model name at the top.
    fn inst_name(&self, id: InstId) -> String {
        let i = self.inst(id);
        if i.prefix.is_empty() {
            i.decl.name.name.clone()
        } else {
            i.prefix.trim_end_matches('.').to_string()
        }
    }

    /// Collects an error once: a declaration instantiated a million times would
    /// report the same error a million times (and look up suggestions for each).
    fn report(&mut self, d: Diagnostic) {
        let key = (d.code, d.primary.as_ref().map(|p| p.span), d.message.clone());
        if self.reported.insert(key) {
            self.diags.push(d);
        }
    }

    fn fail<T>(&mut self, span: Span, code: &'static str, message: &str, label: &str) -> Option<T> {
        self.report(Diagnostic::error(code, message).at(span, label));
        None
    }
}
