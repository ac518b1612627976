//! Instantiation and flattening: walks the component tree of a model, applies
//! modifiers and `extends`, resolves every name, checks every dimension, turns
//! `connect` statements into equations and checks the equation count per component.
//!
//! Two passes: the first creates every parameter, variable and node of the tree, so
//! that the second can lower expressions that refer to anything in scope, declared
//! before or after.

use std::sync::Arc;

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use ehac_dsl::ast::{
    BinaryOp, ComponentDecl, Connect, Element, Equation, EquationKind, Expr, ExprKind, Modifier, Path, TypeRef, UnaryOp,
};
use ehac_dsl::units::{self, Dim};
use ehac_dsl::{Diagnostic, Diagnostics, Span};

use crate::expr::{CmpOp, ExprId, ExprPool, Func1, Func2, Node, ParamId, RelationId, VarId};
use crate::flat::{
    Experiment, FlatEquation, FlatModel, FlatNode, FlatParam, FlatVar, FlatWhen, StateSelect, Trigger, WhenBranch,
};
use crate::library::Library;

/// Flattens the component or model `name` of `library`.
pub fn flatten(library: &Library, name: &str) -> Result<FlatModel, Diagnostics> {
    let Some(decl) = library.component(name) else {
        let mut d = Diagnostic::error("E0202", format!("no model or component named `{name}`"));
        let similar = library.similar_components(name);
        if !similar.is_empty() {
            d = d.with_help(format!("similar names: {}", similar.join(", ")));
        }
        return Err(d.into());
    };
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
    let mut f = Flattener::new(library);
    f.reserve(census);
    let top = f.instantiate(decl, String::new(), None, decl.name.span, Vec::new());
    f.run_jobs();
    f.connect_all();
    let experiment = f.experiment(decl, top);
    f.check_balance(top);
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
        relation_spans,
        nodes,
        experiment,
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

/// An instance's members in declaration order, names borrowed from the
/// declarations. Found by a scan while there are few, as in most components, and
/// through a map beyond that (a model of 200 000 parts): a map per instance was a
/// tenth of the memory of flattening a large model.
#[derive(Default)]
struct Members<'a> {
    list: Vec<(&'a str, Member)>,
    /// Positions in `list`, built once it outgrows [`Members::FEW`].
    index: HashMap<&'a str, usize>,
}

impl<'a> Members<'a> {
    const FEW: usize = 16;

    fn position(&self, name: &str) -> Option<usize> {
        if self.list.len() <= Self::FEW {
            self.list.iter().position(|(n, _)| *n == name)
        } else {
            self.index.get(name).copied()
        }
    }

    fn get(&self, name: &str) -> Option<Member> {
        self.position(name).map(|i| self.list[i].1)
    }

    /// Adds `name`, or gives it the new member and returns `false` if it is taken.
    fn insert(&mut self, name: &'a str, member: Member) -> bool {
        if let Some(i) = self.position(name) {
            self.list[i].1 = member;
            return false;
        }
        self.list.push((name, member));
        if self.list.len() > Self::FEW {
            if self.index.is_empty() {
                self.index = self.list.iter().enumerate().map(|(i, (n, _))| (*n, i)).collect();
            } else {
                self.index.insert(name, self.list.len() - 1);
            }
        }
        true
    }

    fn iter(&self) -> impl Iterator<Item = (&'a str, Member)> + '_ {
        self.list.iter().copied()
    }
}

struct NodeInst<'a> {
    owner: InstId,
    across: Vec<VarId>,
    through: Vec<VarId>,
    domain: &'a str,
    span: Span,
}

/// A modifier on its way down the tree: `parts[depth..]` is what is left of its target.
#[derive(Clone, Copy)]
struct PendingMod<'a> {
    modifier: &'a Modifier,
    depth: usize,
    scope: InstId,
}

impl PendingMod<'_> {
    fn head(&self) -> Option<&str> {
        self.modifier.target.parts.get(self.depth).map(|p| p.name.as_str())
    }

    fn rest(&self) -> usize {
        self.modifier.target.parts.len() - self.depth
    }
}

enum Job<'a> {
    ParamValue {
        param: ParamId,
        expr: &'a Expr,
        scope: InstId,
    },
    Start {
        var: VarId,
        expr: &'a Expr,
        scope: InstId,
    },
    Fixed {
        var: VarId,
        expr: &'a Expr,
        scope: InstId,
    },
    Nominal {
        var: VarId,
        expr: &'a Expr,
        scope: InstId,
    },
    Equation {
        eq: &'a Equation,
        scope: InstId,
        initial: bool,
    },
    Connect {
        connect: &'a Connect,
        scope: InstId,
    },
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

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Side {
    Inside,
    Outside,
}

enum End {
    Node(NodeId, Side),
    Signal(VarId, Side, Role),
}

struct Flattener<'a> {
    library: &'a Library,
    pool: ExprPool,
    vars: Vec<FlatVar>,
    params: Vec<FlatParam>,
    equations: Vec<FlatEquation>,
    initial_equations: Vec<FlatEquation>,
    whens: Vec<FlatWhen>,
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
    connects: Vec<(&'a Connect, InstId)>,
    diags: Diagnostics,
    /// Code, primary span and message of every error collected, to report each once.
    reported: HashSet<(&'static str, Option<Span>, String)>,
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

/// The size of a component's instance tree, counted on the declarations before
/// instantiating, so that the flat arrays are allocated once at their final size:
/// growing them by doubling was a tenth of flattening a 100 000-stage ladder.
#[derive(Clone, Copy, Default)]
struct Census {
    instances: usize,
    params: usize,
    vars: usize,
    nodes: usize,
    /// Equations and connections as written, one job each.
    statements: usize,
}

impl Census {
    /// `open` holds the declarations being counted: a component that contains
    /// itself counts once (instantiating it reports the cycle).
    fn of<'l>(
        library: &'l Library,
        decl: &'l ComponentDecl,
        memo: &mut HashMap<*const ComponentDecl, Census>,
        open: &mut Vec<*const ComponentDecl>,
    ) -> Census {
        let key: *const ComponentDecl = decl;
        if let Some(&known) = memo.get(&key) {
            return known;
        }
        if open.contains(&key) {
            return Census::default();
        }
        open.push(key);
        let mut c = Census {
            instances: 1,
            statements: decl.equations.len() + decl.initial_equations.len() + decl.connections.len(),
            ..Census::default()
        };
        let bases = decl.extends.iter().filter_map(|e| library.component(&e.base.name));
        for base in bases {
            // A base adds its parts and elements, not an instance of its own.
            let b = Census::of(library, base, memo, open);
            c.add(Census {
                instances: b.instances.saturating_sub(1),
                ..b
            });
        }
        for element in &decl.elements {
            match element {
                Element::Parameter(_) => c.params += 1,
                Element::Variable(_) | Element::Port(_) => c.vars += 1,
                Element::Node(n) => {
                    c.nodes += 1;
                    c.vars += library
                        .domain(&n.domain.name)
                        .map_or(0, |d| d.across.len() + d.through.len());
                }
                Element::Instance(i) => {
                    if let Some(child) = library.component(&i.component.name) {
                        c.add(Census::of(library, child, memo, open));
                    }
                }
                Element::Table(_) => {}
            }
        }
        open.pop();
        memo.insert(key, c);
        c
    }

    /// Saturating: a deep tree's count must not wrap around below the limit.
    fn add(&mut self, other: Census) {
        self.instances = self.instances.saturating_add(other.instances);
        self.params = self.params.saturating_add(other.params);
        self.vars = self.vars.saturating_add(other.vars);
        self.nodes = self.nodes.saturating_add(other.nodes);
        self.statements = self.statements.saturating_add(other.statements);
    }
}

/// Parts of a component gathered through its `extends` chain, bases first.
#[derive(Default)]
struct Parts<'a> {
    elements: Vec<&'a Element>,
    equations: Vec<&'a Equation>,
    initial_equations: Vec<&'a Equation>,
    connections: Vec<&'a Connect>,
    extends_mods: Vec<&'a Modifier>,
}

impl<'a> Flattener<'a> {
    fn new(library: &'a Library) -> Self {
        Flattener {
            library,
            pool: ExprPool::new(),
            vars: Vec::new(),
            params: Vec::new(),
            equations: Vec::new(),
            initial_equations: Vec::new(),
            whens: Vec::new(),
            when_assigned: Vec::new(),
            relation_spans: Vec::new(),
            instances: Vec::new(),
            nodes: Vec::new(),
            table_fns: Vec::new(),
            unconnected_inputs: Vec::new(),
            table_by_span: HashMap::default(),
            jobs: Vec::new(),
            connects: Vec::new(),
            diags: Diagnostics::new(),
            reported: HashSet::default(),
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

    fn reserve(&mut self, c: Census) {
        self.instances.reserve(c.instances);
        self.params.reserve(c.params);
        self.vars.reserve(c.vars);
        self.nodes.reserve(c.nodes);
        self.jobs.reserve(c.statements + c.params);
        // A balanced model has an equation per variable.
        self.equations.reserve(c.vars);
    }

    fn inst(&self, id: InstId) -> &Instance<'a> {
        &self.instances[id.0 as usize]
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

    fn collect_parts(&mut self, decl: &'a ComponentDecl, parts: &mut Parts<'a>, stack: &mut Vec<&'a str>) {
        stack.push(&decl.name.name);
        for ext in &decl.extends {
            parts.extends_mods.extend(ext.modifiers.iter());
            let Some(base) = self.library.component(&ext.base.name) else {
                self.report(self.unknown_component(&ext.base.name, ext.base.span));
                continue;
            };
            if stack.contains(&base.name.name.as_str()) {
                self.report(
                    Diagnostic::error("E0212", format!("`{}` extends itself", decl.name.name))
                        .at(ext.base.span, "this `extends` closes a cycle"),
                );
                continue;
            }
            self.collect_parts(base, parts, stack);
        }
        stack.pop();
        parts.elements.extend(decl.elements.iter());
        parts.equations.extend(decl.equations.iter());
        parts.initial_equations.extend(decl.initial_equations.iter());
        parts.connections.extend(decl.connections.iter());
    }

    /// Collects an error once: a declaration instantiated a million times would
    /// report the same error a million times (and look up suggestions for each).
    fn report(&mut self, d: Diagnostic) {
        let key = (d.code, d.primary.as_ref().map(|p| p.span), d.message.clone());
        if self.reported.insert(key) {
            self.diags.push(d);
        }
    }

    fn unknown_component(&self, name: &str, span: Span) -> Diagnostic {
        let mut d =
            Diagnostic::error("E0202", format!("unknown component `{name}`")).at(span, "not found in any library");
        if self.reported.contains(&(d.code, Some(span), d.message.clone())) {
            return d;
        }
        let similar = self.library.similar_components(name);
        if !similar.is_empty() {
            d = d.with_help(format!("did you mean {}?", similar.join(", ")));
        } else {
            d = d.with_help("add the file that declares it with `--lib DIR` or EHAC_LIBRARY_PATH");
        }
        d
    }

    fn instantiate(
        &mut self,
        decl: &'a ComponentDecl,
        prefix: String,
        parent: Option<InstId>,
        span: Span,
        mods: Vec<PendingMod<'a>>,
    ) -> InstId {
        let id = InstId(self.instances.len() as u32);
        self.instances.push(Instance {
            origin: prefix.trim_end_matches('.').into(),
            prefix,
            decl,
            parent,
            span,
            members: Members::default(),
            equations: 0,
        });
        let mut parts = Parts::default();
        self.collect_parts(decl, &mut parts, &mut Vec::new());
        // Modifiers from the instantiation win over those of `extends` clauses.
        let mut mods = mods;
        let outer_count = mods.len();
        mods.extend(parts.extends_mods.iter().map(|&m| PendingMod {
            modifier: m,
            depth: 0,
            scope: id,
        }));
        let mut used = vec![false; mods.len()];
        for &element in &parts.elements {
            self.add_element(id, element, &mods, &mut used);
        }
        for (m, used) in mods.iter().zip(&used).take(outer_count) {
            if !used {
                let target = &m.modifier.target.parts[m.depth];
                self.report(
                    Diagnostic::error(
                        "E0203",
                        format!("`{}` has no parameter or element `{}`", decl.name.name, target.name),
                    )
                    .at(target.span, "no such element")
                    .with_help(self.member_help(id)),
                );
            }
        }
        for (m, used) in mods.iter().zip(&used).skip(outer_count) {
            if !used {
                let target = &m.modifier.target.parts[m.depth];
                self.report(
                    Diagnostic::error(
                        "E0203",
                        format!("base of `{}` has no element `{}`", decl.name.name, target.name),
                    )
                    .at(target.span, "no such element"),
                );
            }
        }
        for eq in parts.equations {
            self.jobs.push(Job::Equation {
                eq,
                scope: id,
                initial: false,
            });
        }
        for eq in parts.initial_equations {
            self.jobs.push(Job::Equation {
                eq,
                scope: id,
                initial: true,
            });
        }
        for c in parts.connections {
            self.jobs.push(Job::Connect { connect: c, scope: id });
        }
        id
    }

    /// Whether instance `id` or one of its ancestors is an instance of `decl`.
    fn is_inside(&self, id: InstId, decl: &ComponentDecl) -> bool {
        let mut at = Some(id);
        while let Some(inst) = at.map(|i| self.inst(i)) {
            if std::ptr::eq(inst.decl, decl) {
                return true;
            }
            at = inst.parent;
        }
        false
    }

    fn member_help(&self, id: InstId) -> String {
        let names: Vec<&str> = self.inst(id).members.iter().map(|(name, _)| name).collect();
        if names.is_empty() {
            "it has no elements".to_string()
        } else {
            format!("its elements are: {}", names.join(", "))
        }
    }

    fn declare(&mut self, id: InstId, name: &'a str, span: Span, member: Member) {
        if !self.inst_mut(id).members.insert(name, member) {
            self.report(
                Diagnostic::error(
                    "E0204",
                    format!("`{name}` is declared twice in `{}`", self.inst(id).decl.name.name),
                )
                .at(span, "declared again here"),
            );
        }
    }

    /// Modifiers aimed at element `name`, outer ones first; marks them used.
    fn take_mods(mods: &[PendingMod<'a>], used: &mut [bool], name: &str) -> Vec<PendingMod<'a>> {
        let mut out = Vec::new();
        for (i, m) in mods.iter().enumerate() {
            if m.head() == Some(name) {
                used[i] = true;
                out.push(*m);
            }
        }
        out
    }

    fn add_element(&mut self, id: InstId, element: &'a Element, mods: &[PendingMod<'a>], used: &mut [bool]) {
        match element {
            Element::Parameter(p) => {
                let name = &p.name.name;
                let mine = Self::take_mods(mods, used, name);
                let dim = self.type_dim(p.ty.as_ref());
                let param = ParamId(self.params.len() as u32);
                let nan = self.pool.constant(f64::NAN);
                let boolean = matches!(&p.ty, Some(TypeRef::Quantity(q)) if q.name == "Boolean");
                let full = self.full_name(id, name);
                self.params.push(FlatParam {
                    name: full,
                    dim,
                    value: nan,
                    structural: p.structural,
                    boolean,
                    span: p.name.span,
                });
                self.declare(id, name, p.name.span, Member::Param(param));
                let mut value = p.default.as_ref().map(|e| (e, id));
                for m in mine.iter().rev() {
                    if m.rest() == 1 {
                        value = Some((&m.modifier.value, m.scope));
                    } else {
                        self.attribute_error(m, "a parameter has no attributes");
                    }
                }
                match value {
                    Some((expr, scope)) => self.jobs.push(Job::ParamValue { param, expr, scope }),
                    None => {
                        let at = self.inst(id).span;
                        self.report(
                            Diagnostic::error(
                                "E0206",
                                format!("parameter `{}` has no value", self.params[param.0 as usize].name),
                            )
                            .at(at, "instantiated here without a value")
                            .with_label(p.name.span, "declared without a default")
                            .with_help(format!("give it a value with a modifier, e.g. `({name} = ...)`")),
                        );
                    }
                }
            }
            Element::Variable(v) => {
                let var = self.new_var(id, &v.name.name, v.ty.as_ref(), v.name.span);
                self.vars[var.0 as usize].discrete = v.discrete;
                self.declare(id, &v.name.name, v.name.span, Member::Var(var, Role::Local));
                self.attributes(id, var, &v.attributes, mods, used, &v.name.name);
            }
            Element::Port(port) => {
                let var = self.new_var(id, &port.name.name, port.ty.as_ref(), port.name.span);
                let role = match port.direction {
                    ehac_dsl::ast::Direction::Input => Role::Input,
                    ehac_dsl::ast::Direction::Output => Role::Output,
                };
                self.declare(id, &port.name.name, port.name.span, Member::Var(var, role));
                self.attributes(id, var, &port.attributes, mods, used, &port.name.name);
            }
            Element::Node(n) => {
                for m in Self::take_mods(mods, used, &n.name.name) {
                    self.attribute_error(&m, "a node cannot be modified");
                }
                let Some(domain) = self.library.domain(&n.domain.name) else {
                    self.report(
                        Diagnostic::error("E0202", format!("unknown domain `{}`", n.domain.name))
                            .at(n.domain.span, "not found in any library"),
                    );
                    return;
                };
                let node = NodeId(self.nodes.len() as u32);
                let mut across = Vec::new();
                let mut through = Vec::new();
                for (list, out) in [(&domain.across, &mut across), (&domain.through, &mut through)] {
                    for dv in list {
                        let full = [n.name.name.as_str(), ".", dv.name.name.as_str()].concat();
                        let dim = self.type_dim(Some(&dv.ty));
                        out.push(self.push_var(id, &full, dim, n.name.span));
                    }
                }
                self.nodes.push(NodeInst {
                    owner: id,
                    across,
                    through,
                    domain: &domain.name.name,
                    span: n.name.span,
                });
                self.declare(id, &n.name.name, n.name.span, Member::Node(node));
            }
            Element::Table(t) => {
                for m in Self::take_mods(mods, used, &t.name.name) {
                    self.attribute_error(&m, "a table cannot be modified");
                }
                if let Some(f) = self.table_fn(t) {
                    self.declare(id, &t.name.name, t.name.span, Member::Table(f));
                } else {
                    self.declare(id, &t.name.name, t.name.span, Member::Broken);
                }
            }
            Element::Instance(inst) => {
                let name = &inst.name.name;
                let mut child_mods: Vec<PendingMod<'a>> = Self::take_mods(mods, used, name)
                    .into_iter()
                    .filter_map(|m| {
                        if m.rest() == 1 {
                            self.attribute_error(&m, "a component cannot be given a value");
                            None
                        } else {
                            Some(PendingMod {
                                depth: m.depth + 1,
                                ..m
                            })
                        }
                    })
                    .collect();
                child_mods.extend(inst.modifiers.iter().map(|m| PendingMod {
                    modifier: m,
                    depth: 0,
                    scope: id,
                }));
                let Some(decl) = self.library.component(&inst.component.name) else {
                    self.report(self.unknown_component(&inst.component.name, inst.component.span));
                    self.declare(id, name, inst.name.span, Member::Broken);
                    return;
                };
                if self.is_inside(id, decl) {
                    self.report(
                        Diagnostic::error("E0213", format!("`{}` contains an instance of itself", decl.name.name))
                            .at(inst.component.span, "instantiated inside itself")
                            .with_help("a component cannot contain itself, directly or through its parts"),
                    );
                    self.declare(id, name, inst.name.span, Member::Broken);
                    return;
                }
                let prefix = [&self.full_name(id, name), "."].concat();
                let child = self.instantiate(decl, prefix, Some(id), inst.name.span, child_mods);
                self.declare(id, name, inst.name.span, Member::Instance(child));
            }
        }
    }

    /// Builds (once per declaration) the table behind a `table` declaration, data
    /// converted from the declared units to SI.
    fn table_fn(&mut self, t: &ehac_dsl::ast::TableDecl) -> Option<usize> {
        use crate::table::{Method, Table};
        use ehac_dsl::ast::TableData;
        if let Some(&f) = self.table_by_span.get(&t.span) {
            return Some(f);
        }
        let method = match t.method.name.as_str() {
            "linear" => Method::Linear,
            "akima" => Method::Akima,
            other => {
                return self.fail(
                    t.method.span,
                    "E0222",
                    &format!("unknown interpolation `{other}`"),
                    "expected `linear` or `akima`",
                );
            }
        };
        let mut scale_dim = |ty: &TypeRef| -> (f64, Dim) {
            match ty {
                TypeRef::Unit(u) => units::parse_unit(&u.text)
                    .map(|u| (u.scale, u.dim))
                    .unwrap_or((1.0, Dim::NONE)),
                TypeRef::Quantity(_) => (1.0, self.type_dim(Some(ty))),
            }
        };
        let inputs: Vec<(f64, Dim)> = t.inputs.iter().map(&mut scale_dim).collect();
        let (out_scale, out_dim) = scale_dim(&t.output);
        let (rows, span) = match &t.data {
            TableData::Rows { rows, span } => (rows, *span),
            TableData::File { path, span } => {
                return self.fail(
                    *span,
                    "E0222",
                    &format!("table file `{path}` was not loaded"),
                    "the loader reads table files",
                );
            }
        };
        let built = if inputs.len() == 1 {
            let x = rows
                .iter()
                .map(|r| r.first().copied().unwrap_or(f64::NAN) * inputs[0].0)
                .collect();
            let y = rows
                .iter()
                .map(|r| if r.len() == 2 { r[1] * out_scale } else { f64::NAN })
                .collect();
            if rows.iter().any(|r| r.len() != 2) {
                Err("a 1-D table needs rows of two values: input, output".to_string())
            } else {
                Table::new_1d(method, x, y)
            }
        } else {
            let u2: Vec<f64> = rows
                .first()
                .map(|r| r.iter().skip(1).map(|v| v * inputs[1].0).collect())
                .unwrap_or_default();
            let body = rows.get(1..).unwrap_or_default();
            let u1 = body
                .iter()
                .map(|r| r.first().copied().unwrap_or(f64::NAN) * inputs[0].0)
                .collect();
            if body.iter().any(|r| r.len() != u2.len() + 1) {
                Err(format!(
                    "every row of this 2-D table needs {} values: the first input, then one per column",
                    u2.len() + 1
                ))
            } else {
                let values = body.iter().flat_map(|r| r[1..].iter().map(|v| v * out_scale)).collect();
                Table::new_2d(method, u1, u2, values)
            }
        };
        let table = match built {
            Ok(table) => table,
            Err(message) => return self.fail(span, "E0222", &format!("bad table data: {message}"), "in these data"),
        };
        let id = self.pool.add_table(table);
        self.table_fns.push(TableFn {
            table: id,
            inputs: inputs.iter().map(|i| i.1).collect(),
            output: out_dim,
        });
        self.table_by_span.insert(t.span, self.table_fns.len() - 1);
        Some(self.table_fns.len() - 1)
    }

    fn attribute_error(&mut self, m: &PendingMod<'a>, why: &str) {
        self.report(
            Diagnostic::error("E0203", format!("cannot modify `{}`", m.modifier.target.dotted()))
                .at(m.modifier.target.span, why),
        );
    }

    fn attributes(
        &mut self,
        id: InstId,
        var: VarId,
        attrs: &'a [Modifier],
        mods: &[PendingMod<'a>],
        used: &mut [bool],
        name: &str,
    ) {
        let mut start: Option<(&'a Expr, InstId)> = None;
        let mut fixed: Option<(&'a Expr, InstId)> = None;
        let mut nominal: Option<(&'a Expr, InstId)> = None;
        let local = attrs.iter().map(|m| PendingMod {
            modifier: m,
            depth: 0,
            scope: id,
        });
        let outer = Self::take_mods(mods, used, name).into_iter().map(|m| PendingMod {
            depth: m.depth + 1,
            ..m
        });
        // Outer modifiers come last so they win.
        let all: Vec<PendingMod<'a>> = local.chain(outer.collect::<Vec<_>>().into_iter().rev()).collect();
        for m in all {
            if m.rest() != 1 {
                self.attribute_error(
                    &m,
                    "expected an attribute: `start`, `fixed`, `nominal` or `stateSelect`",
                );
                continue;
            }
            match m.head() {
                Some("start") => start = Some((&m.modifier.value, m.scope)),
                Some("fixed") => fixed = Some((&m.modifier.value, m.scope)),
                Some("nominal") => nominal = Some((&m.modifier.value, m.scope)),
                Some("stateSelect") => self.state_select(var, &m.modifier.value),
                _ => self.attribute_error(
                    &m,
                    "a variable's attributes are `start`, `fixed`, `nominal` and `stateSelect`",
                ),
            }
        }
        if let Some((expr, scope)) = start {
            self.jobs.push(Job::Start { var, expr, scope });
        }
        if let Some((expr, scope)) = fixed {
            self.jobs.push(Job::Fixed { var, expr, scope });
        }
        if let Some((expr, scope)) = nominal {
            self.jobs.push(Job::Nominal { var, expr, scope });
        }
    }

    fn state_select(&mut self, var: VarId, value: &Expr) {
        let choice = match &value.kind {
            ExprKind::Path(path) => StateSelect::from_name(&path.dotted()),
            _ => None,
        };
        match choice {
            Some(choice) => self.vars[var.0 as usize].state_select = choice,
            None => self.diags.push(
                Diagnostic::error(
                    "E0230",
                    "`stateSelect` must be `never`, `avoid`, `default`, `prefer` or `always`",
                )
                .at(value.span, "not a state selection"),
            ),
        }
    }

    fn type_dim(&mut self, ty: Option<&TypeRef>) -> Dim {
        match ty {
            None => Dim::NONE,
            Some(TypeRef::Quantity(q)) => units::quantity(&q.name).unwrap_or_else(|| {
                self.report(
                    Diagnostic::error("E0302", format!("unknown quantity `{}`", q.name))
                        .at(q.span, "not a known quantity")
                        .with_help("use a quantity such as `Voltage` or a unit in brackets such as `[N*s/m]`"),
                );
                Dim::NONE
            }),
            Some(TypeRef::Unit(u)) => match units::parse_unit(&u.text) {
                Ok(unit) => unit.dim,
                Err(e) => {
                    self.report(Diagnostic::error("E0102", e.message).at(u.span, "in this unit"));
                    Dim::NONE
                }
            },
        }
    }

    fn new_var(&mut self, id: InstId, name: &str, ty: Option<&TypeRef>, span: Span) -> VarId {
        let dim = self.type_dim(ty);
        self.push_var(id, name, dim, span)
    }

    /// `name` inside instance `id`: `motor.r.R`. Concatenated rather than formatted,
    /// since a large model names millions of variables.
    fn full_name(&self, id: InstId, name: &str) -> String {
        [self.inst(id).prefix.as_str(), name].concat()
    }

    fn push_var(&mut self, id: InstId, name: &str, dim: Dim, span: Span) -> VarId {
        let var = VarId(self.vars.len() as u32);
        let full = self.full_name(id, name);
        self.vars.push(FlatVar {
            name: full,
            dim,
            start: None,
            start_span: None,
            fixed: None,
            state_select: StateSelect::Default,
            nominal: None,
            discrete: false,
            span,
        });
        var
    }

    fn run_jobs(&mut self) {
        let jobs = std::mem::take(&mut self.jobs);
        let params_ctx = Ctx {
            params_only: true,
            no_event: true,
        };
        for job in &jobs {
            match *job {
                Job::ParamValue { param, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        continue;
                    };
                    let (dim, span) = (self.params[param.0 as usize].dim, self.params[param.0 as usize].span);
                    match (self.params[param.0 as usize].boolean, ty) {
                        (true, Ty::Bool) => {}
                        (true, _) => self.report(
                            Diagnostic::error("E0303", "a Boolean parameter needs `true`, `false` or a condition")
                                .at(expr.span, "a number here")
                                .with_label(span, "declared Boolean"),
                        ),
                        (false, _) => self.expect_dim(ty, dim, expr.span, span, "parameter"),
                    }
                    self.params[param.0 as usize].value = value;
                }
                Job::Start { var, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        continue;
                    };
                    let (dim, span) = (self.vars[var.0 as usize].dim, self.vars[var.0 as usize].span);
                    self.expect_dim(ty, dim, expr.span, span, "start value of");
                    self.vars[var.0 as usize].start = Some(value);
                    self.vars[var.0 as usize].start_span = Some(expr.span);
                }
                Job::Nominal { var, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        continue;
                    };
                    let (dim, span) = (self.vars[var.0 as usize].dim, self.vars[var.0 as usize].span);
                    self.expect_dim(ty, dim, expr.span, span, "nominal value of");
                    self.vars[var.0 as usize].nominal = Some(value);
                }
                Job::Fixed { var, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        continue;
                    };
                    match (ty, self.pool.as_const(value)) {
                        (Ty::Bool, Some(v)) => self.vars[var.0 as usize].fixed = Some(v != 0.0),
                        _ => self.report(
                            Diagnostic::error("E0213", "`fixed` must be `true` or `false`")
                                .at(expr.span, "not a constant boolean"),
                        ),
                    }
                }
                Job::Equation { eq, scope, initial } => self.equation(eq, scope, initial),
                Job::Connect { connect, scope } => self.connects.push((connect, scope)),
            }
        }
    }

    /// Checks that a value of type `ty` fits a declaration of dimension `dim`.
    fn expect_dim(&mut self, ty: Ty, dim: Dim, value_span: Span, decl_span: Span, what: &str) {
        match ty {
            Ty::Num(None) => {}
            Ty::Num(Some(d)) if d == dim => {}
            Ty::Num(Some(d)) => self.report(
                Diagnostic::error(
                    "E0301",
                    format!(
                        "unit mismatch: {what} `{}` is in {dim}, the value is in {d}",
                        self.span_text(decl_span)
                    ),
                )
                .at(value_span, format!("this is in {d}"))
                .with_label(decl_span, format!("declared in {dim}")),
            ),
            Ty::Bool => self
                .diags
                .push(Diagnostic::error("E0303", "expected a number, found a boolean").at(value_span, "a condition")),
        }
    }

    fn span_text(&self, span: Span) -> String {
        // Declarations are identified by name; the span is the name's.
        let var = self.vars.iter().find(|v| v.span == span).map(|v| v.name.clone());
        var.or_else(|| self.params.iter().find(|p| p.span == span).map(|p| p.name.clone()))
            .unwrap_or_default()
    }

    fn equation(&mut self, eq: &'a Equation, scope: InstId, initial: bool) {
        let ctx = Ctx {
            params_only: false,
            no_event: initial,
        };
        match &eq.kind {
            EquationKind::Simple { lhs, rhs } => {
                let (Some((l, lt)), Some((r, rt))) = (self.lower(scope, lhs, ctx), self.lower(scope, rhs, ctx)) else {
                    return;
                };
                match (lt, rt) {
                    (Ty::Num(Some(a)), Ty::Num(Some(b))) if a != b => {
                        self.report(
                            Diagnostic::error(
                                "E0301",
                                format!("unit mismatch in equation: left side is in {a}, right side is in {b}"),
                            )
                            .at(eq.span, "both sides must have the same unit")
                            .with_label(lhs.span, format!("{a}"))
                            .with_label(rhs.span, format!("{b}")),
                        );
                        return;
                    }
                    (Ty::Bool, _) | (_, Ty::Bool) => {
                        self.report(
                            Diagnostic::error("E0303", "an equation relates numbers, not conditions")
                                .at(eq.span, "boolean here"),
                        );
                        return;
                    }
                    _ => {}
                }
                let residual = self.pool.sub(l, r);
                let origin = self.inst(scope).origin.clone();
                let flat = FlatEquation {
                    residual,
                    span: eq.span,
                    origin,
                };
                if initial {
                    self.initial_equations.push(flat);
                } else {
                    self.equations.push(flat);
                    self.inst_mut(scope).equations += 1;
                }
            }
            EquationKind::When { branches } if !initial => self.when(eq, branches, scope),
            EquationKind::When { .. } => self.report(
                Diagnostic::error("E0214", "`when` cannot appear in initial equations")
                    .at(eq.span, "move it to `equations`"),
            ),
            EquationKind::Reinit { .. } => self.report(
                Diagnostic::error("E0214", "`reinit` is only allowed inside `when`").at(eq.span, "outside a `when`"),
            ),
        }
    }

    /// Lowers a `when` statement: each branch's trigger, assignments to discrete
    /// variables and `reinit`s. Each assigned variable counts as one equation.
    fn when(&mut self, eq: &'a Equation, branches: &'a [ehac_dsl::ast::WhenBranch], scope: InstId) {
        // Values computed at an event are evaluated once, so their comparisons need
        // no events of their own.
        let ctx = Ctx {
            params_only: false,
            no_event: true,
        };
        let mut assigned: Vec<VarId> = Vec::new();
        let mut flat = FlatWhen {
            branches: Vec::new(),
            span: eq.span,
        };
        for branch in branches {
            let Some(trigger) = self.trigger(scope, &branch.condition) else {
                continue;
            };
            let mut out = WhenBranch {
                trigger,
                assignments: Vec::new(),
                reinits: Vec::new(),
                span: branch.span,
            };
            for inner in &branch.equations {
                match &inner.kind {
                    EquationKind::Simple { lhs, rhs } => {
                        let ExprKind::Path(path) = &lhs.kind else {
                            self.report(
                                Diagnostic::error("E0219", "the left side of an equation in `when` must be a variable")
                                    .at(lhs.span, "not a variable")
                                    .with_help("write `v = expression`; v becomes a discrete variable"),
                            );
                            continue;
                        };
                        let (Some((target, tt)), Some((value, vt))) =
                            (self.lower_path(scope, path, ctx), self.lower(scope, rhs, ctx))
                        else {
                            continue;
                        };
                        let Node::Var(v) = self.pool.node(target) else {
                            self.report(
                                Diagnostic::error("E0219", "only variables can be assigned in `when`")
                                    .at(lhs.span, "not a variable"),
                            );
                            continue;
                        };
                        if self
                            .unify(tt, vt, lhs.span, rhs.span, "the two sides of this assignment")
                            .is_none()
                        {
                            continue;
                        }
                        self.vars[v.0 as usize].discrete = true;
                        if !assigned.contains(&v) {
                            assigned.push(v);
                        }
                        out.assignments.push((v, value, inner.span));
                    }
                    EquationKind::Reinit { target, value } => {
                        let (Some((t, tt)), Some((val, vt))) =
                            (self.lower_path(scope, target, ctx), self.lower(scope, value, ctx))
                        else {
                            continue;
                        };
                        let Node::Var(v) = self.pool.node(t) else {
                            self.report(
                                Diagnostic::error("E0219", "`reinit` needs a variable")
                                    .at(target.span, "not a variable"),
                            );
                            continue;
                        };
                        if self
                            .unify(tt, vt, target.span, value.span, "the variable and its new value")
                            .is_some()
                        {
                            out.reinits.push((v, val, inner.span));
                        }
                    }
                    EquationKind::When { .. } => self.report(
                        Diagnostic::error("E0214", "`when` statements cannot be nested").at(inner.span, "nested here"),
                    ),
                }
            }
            flat.branches.push(out);
        }
        self.when_assigned.resize(self.vars.len(), false);
        for v in assigned {
            if std::mem::replace(&mut self.when_assigned[v.0 as usize], true) {
                self.report(
                    Diagnostic::error(
                        "E0220",
                        format!(
                            "`{}` is assigned in more than one `when` statement",
                            self.vars[v.0 as usize].name
                        ),
                    )
                    .at(eq.span, "assigned again here")
                    .with_help("use `elsewhen` branches of one `when` statement"),
                );
            }
            self.inst_mut(scope).equations += 1;
        }
        self.whens.push(flat);
    }

    fn trigger(&mut self, scope: InstId, condition: &'a Expr) -> Option<Trigger> {
        if let ExprKind::Call { function, args } = &condition.kind {
            if function.name == "sample" {
                if args.len() != 2 {
                    return self.fail(
                        condition.span,
                        "E0215",
                        "`sample` takes 2 arguments: start and period",
                        "here",
                    );
                }
                let params = Ctx {
                    params_only: true,
                    no_event: true,
                };
                let (start, st) = self.lower(scope, &args[0], params)?;
                let (period, pt) = self.lower(scope, &args[1], params)?;
                let seconds = Ty::Num(Some(units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE)));
                self.unify(st, seconds, args[0].span, args[0].span, "the start of `sample`")?;
                self.unify(pt, seconds, args[1].span, args[1].span, "the period of `sample`")?;
                return Some(Trigger::Sample { start, period });
            }
        }
        let (c, ty) = self.lower(
            scope,
            condition,
            Ctx {
                params_only: false,
                no_event: false,
            },
        )?;
        if ty != Ty::Bool {
            return self.fail(
                condition.span,
                "E0303",
                "a `when` condition must be a condition or `sample(start, period)`",
                "a number here",
            );
        }
        Some(Trigger::Condition(c))
    }

    fn lower(&mut self, scope: InstId, e: &Expr, ctx: Ctx) -> Option<(ExprId, Ty)> {
        match &e.kind {
            ExprKind::Number { value, unit } => match unit {
                None => Some((self.pool.constant(*value), Ty::Num(None))),
                Some(u) => match units::parse_unit(&u.text) {
                    Ok(unit) => Some((self.pool.constant(value * unit.scale), Ty::Num(Some(unit.dim)))),
                    Err(err) => {
                        self.report(Diagnostic::error("E0102", err.message).at(u.span, "in this unit"));
                        None
                    }
                },
            },
            ExprKind::Bool(b) => Some((self.pool.constant(f64::from(u8::from(*b))), Ty::Bool)),
            ExprKind::Path(path) => self.lower_path(scope, path, ctx),
            ExprKind::Unary { op, operand } => {
                let (a, ty) = self.lower(scope, operand, ctx)?;
                match (op, ty) {
                    (UnaryOp::Neg, Ty::Num(_)) => Some((self.pool.neg(a), ty)),
                    (UnaryOp::Not, Ty::Bool) => Some((self.pool.not(a), Ty::Bool)),
                    (UnaryOp::Neg, Ty::Bool) => self.fail(e.span, "E0303", "cannot negate a condition", "use `not`"),
                    (UnaryOp::Not, Ty::Num(_)) => {
                        self.fail(e.span, "E0303", "`not` needs a condition", "a number here")
                    }
                }
            }
            ExprKind::Binary { op, lhs, rhs } => self.lower_binary(scope, *op, lhs, rhs, e.span, ctx),
            ExprKind::Call { function, args } => {
                self.lower_call(scope, &function.name, function.span, args, e.span, ctx)
            }
            ExprKind::If { branches, otherwise } => {
                let (mut acc, mut acc_ty) = self.lower(scope, otherwise, ctx)?;
                for (cond, value) in branches.iter().rev() {
                    let (c, ct) = self.lower(scope, cond, ctx)?;
                    if ct != Ty::Bool {
                        return self.fail(
                            cond.span,
                            "E0303",
                            "an `if` condition must be a comparison or boolean",
                            "a number here",
                        );
                    }
                    let (v, vt) = self.lower(scope, value, ctx)?;
                    acc_ty = self.unify(vt, acc_ty, value.span, otherwise.span, "the branches of this `if`")?;
                    acc = self.pool.select(c, v, acc);
                }
                Some((acc, acc_ty))
            }
        }
    }

    fn fail<T>(&mut self, span: Span, code: &'static str, message: &str, label: &str) -> Option<T> {
        self.report(Diagnostic::error(code, message).at(span, label));
        None
    }

    /// The common dimension of two operands that must agree (sum, comparison, `if`).
    fn unify(&mut self, a: Ty, b: Ty, a_span: Span, b_span: Span, what: &str) -> Option<Ty> {
        match (a, b) {
            (Ty::Bool, Ty::Bool) => Some(Ty::Bool),
            (Ty::Num(x), Ty::Num(None)) => Some(Ty::Num(x)),
            (Ty::Num(None), Ty::Num(y)) => Some(Ty::Num(y)),
            (Ty::Num(Some(x)), Ty::Num(Some(y))) if x == y => Some(a),
            (Ty::Num(Some(x)), Ty::Num(Some(y))) => {
                self.report(
                    Diagnostic::error("E0301", format!("unit mismatch: {what} are in {x} and {y}"))
                        .at(a_span, format!("{x}"))
                        .with_label(b_span, format!("{y}")),
                );
                None
            }
            _ => {
                self.report(
                    Diagnostic::error("E0303", format!("{what} mix a number and a condition"))
                        .at(a_span, "this")
                        .with_label(b_span, "and this"),
                );
                None
            }
        }
    }

    fn lower_binary(
        &mut self,
        scope: InstId,
        op: BinaryOp,
        lhs: &Expr,
        rhs: &Expr,
        span: Span,
        ctx: Ctx,
    ) -> Option<(ExprId, Ty)> {
        let (a, at) = self.lower(scope, lhs, ctx)?;
        let (b, bt) = self.lower(scope, rhs, ctx)?;
        let num = |t: Ty| match t {
            Ty::Num(d) => Some(d),
            Ty::Bool => None,
        };
        match op {
            BinaryOp::And | BinaryOp::Or => {
                if at != Ty::Bool || bt != Ty::Bool {
                    return self.fail(
                        span,
                        "E0303",
                        "`and`/`or` need conditions on both sides",
                        "a number here",
                    );
                }
                let e = if op == BinaryOp::And {
                    self.pool.and(a, b)
                } else {
                    self.pool.or(a, b)
                };
                Some((e, Ty::Bool))
            }
            BinaryOp::Add | BinaryOp::Sub => {
                let ty = self.unify(at, bt, lhs.span, rhs.span, "the terms of this sum")?;
                if ty == Ty::Bool {
                    return self.fail(span, "E0303", "cannot add conditions", "booleans here");
                }
                let e = if op == BinaryOp::Add {
                    self.pool.add(a, b)
                } else {
                    self.pool.sub(a, b)
                };
                Some((e, ty))
            }
            BinaryOp::Mul | BinaryOp::Div => {
                let (Some(da), Some(db)) = (num(at), num(bt)) else {
                    return self.fail(span, "E0303", "cannot multiply conditions", "booleans here");
                };
                let dim = match (da, db) {
                    (None, None) => None,
                    (x, y) => {
                        let (x, y) = (x.unwrap_or(Dim::NONE), y.unwrap_or(Dim::NONE));
                        Some(if op == BinaryOp::Mul { x.mul(y) } else { x.div(y) })
                    }
                };
                let e = if op == BinaryOp::Mul {
                    self.pool.mul(a, b)
                } else {
                    self.pool.div(a, b)
                };
                Some((e, Ty::Num(dim)))
            }
            BinaryOp::Pow => self.lower_pow(a, at, b, bt, lhs.span, rhs.span),
            BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge | BinaryOp::Eq | BinaryOp::Ne => {
                let ty = self.unify(at, bt, lhs.span, rhs.span, "the sides of this comparison")?;
                if ty == Ty::Bool {
                    return self.fail(span, "E0303", "cannot compare conditions", "booleans here");
                }
                let cmp = match op {
                    BinaryOp::Lt => CmpOp::Lt,
                    BinaryOp::Le => CmpOp::Le,
                    BinaryOp::Gt => CmpOp::Gt,
                    BinaryOp::Ge => CmpOp::Ge,
                    BinaryOp::Eq => CmpOp::Eq,
                    _ => CmpOp::Ne,
                };
                let e = if ctx.no_event {
                    self.pool.cmp(cmp, a, b)
                } else {
                    let e = self.pool.relation_node(cmp, a, b);
                    if let Node::Relation(r) = self.pool.node(e) {
                        self.relation_spans.push((r, span));
                    }
                    e
                };
                Some((e, Ty::Bool))
            }
        }
    }

    fn lower_pow(&mut self, a: ExprId, at: Ty, b: ExprId, bt: Ty, a_span: Span, b_span: Span) -> Option<(ExprId, Ty)> {
        let (Ty::Num(da), Ty::Num(db)) = (at, bt) else {
            return self.fail(a_span.to(b_span), "E0303", "`^` needs numbers", "a condition here");
        };
        if let Some(d) = db.filter(|d| !d.is_none()) {
            return self.fail(
                b_span,
                "E0301",
                &format!("an exponent must be dimensionless, this one is in {d}"),
                "exponent",
            );
        }
        let Some(base) = da.filter(|d| !d.is_none()) else {
            return Some((self.pool.pow(a, b), Ty::Num(da)));
        };
        match self.pool.as_const(b) {
            Some(n) if n.fract() == 0.0 && n.abs() < 64.0 => {
                Some((self.pool.powi(a, n as i32), Ty::Num(Some(base.powi(n as i32)))))
            }
            Some(h) if h == 0.5 => match base.sqrt() {
                Some(d) => Some((self.pool.f1(Func1::Sqrt, a), Ty::Num(Some(d)))),
                None => self.fail(
                    a_span,
                    "E0301",
                    &format!("the square root of {base} has no unit"),
                    "base",
                ),
            },
            _ => self.fail(
                b_span,
                "E0301",
                &format!("a base in {base} needs a constant integer exponent"),
                "the exponent decides the unit, so it must be a constant",
            ),
        }
    }

    fn lower_call(
        &mut self,
        scope: InstId,
        name: &str,
        name_span: Span,
        args: &[Expr],
        span: Span,
        ctx: Ctx,
    ) -> Option<(ExprId, Ty)> {
        let arity = |n: usize, this: &mut Self| -> Option<()> {
            if args.len() == n {
                Some(())
            } else {
                this.fail(
                    span,
                    "E0215",
                    &format!(
                        "`{name}` takes {n} argument{}, found {}",
                        if n == 1 { "" } else { "s" },
                        args.len()
                    ),
                    "here",
                )
            }
        };
        if let Some(Member::Broken) = self.inst(scope).members.get(name) {
            return None;
        }
        if let Some(Member::Table(f)) = self.inst(scope).members.get(name) {
            let n = self.table_fns[f].inputs.len();
            arity(n, self)?;
            let mut lowered = Vec::new();
            for (i, arg) in args.iter().enumerate() {
                let (e, ty) = self.lower(scope, arg, ctx)?;
                let want = Ty::Num(Some(self.table_fns[f].inputs[i]));
                self.unify(ty, want, arg.span, arg.span, "a table input and its declared unit")?;
                lowered.push(e);
            }
            let (a, b) = (lowered[0], *lowered.last().unwrap_or(&lowered[0]));
            let table = self.table_fns[f].table;
            return Some((self.pool.table(table, a, b, 0), Ty::Num(Some(self.table_fns[f].output))));
        }
        if name == "der" {
            arity(1, self)?;
            if ctx.params_only {
                return self.fail(span, "E0207", "a parameter cannot depend on a derivative", "here");
            }
            let ExprKind::Path(path) = &args[0].kind else {
                return self.fail(args[0].span, "E0216", "`der` takes a variable", "not a variable");
            };
            let (v, ty) = self.lower_path(scope, path, ctx)?;
            let crate::expr::Node::Var(var) = self.pool.node(v) else {
                return self.fail(
                    args[0].span,
                    "E0216",
                    "`der` takes a variable",
                    "a parameter or constant",
                );
            };
            let dim = match ty {
                Ty::Num(d) => d
                    .unwrap_or(Dim::NONE)
                    .div(units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE)),
                Ty::Bool => return self.fail(args[0].span, "E0303", "`der` of a condition", "boolean"),
            };
            return Some((self.pool.der(var), Ty::Num(Some(dim))));
        }
        if name == "pre" {
            arity(1, self)?;
            let ExprKind::Path(path) = &args[0].kind else {
                return self.fail(args[0].span, "E0216", "`pre` takes a variable", "not a variable");
            };
            let (v, ty) = self.lower_path(scope, path, ctx)?;
            let Node::Var(var) = self.pool.node(v) else {
                return self.fail(
                    args[0].span,
                    "E0216",
                    "`pre` takes a variable",
                    "a parameter or constant",
                );
            };
            return Some((self.pool.pre(var), ty));
        }
        if name == "sample" {
            return self.fail(
                span,
                "E0221",
                "`sample(start, period)` can only be the condition of a `when`",
                "here",
            );
        }
        if name == "noEvent" || name == "smooth" {
            let n = if name == "smooth" { 2 } else { 1 };
            arity(n, self)?;
            return self.lower(scope, &args[n - 1], Ctx { no_event: true, ..ctx });
        }
        let f1 = match name {
            "sin" => Some(Func1::Sin),
            "cos" => Some(Func1::Cos),
            "tan" => Some(Func1::Tan),
            "asin" => Some(Func1::Asin),
            "acos" => Some(Func1::Acos),
            "atan" => Some(Func1::Atan),
            "sinh" => Some(Func1::Sinh),
            "cosh" => Some(Func1::Cosh),
            "tanh" => Some(Func1::Tanh),
            "exp" => Some(Func1::Exp),
            "log" | "ln" => Some(Func1::Log),
            "log10" => Some(Func1::Log10),
            "sqrt" => Some(Func1::Sqrt),
            "abs" => Some(Func1::Abs),
            "sign" => Some(Func1::Sign),
            _ => None,
        };
        if let Some(f) = f1 {
            arity(1, self)?;
            let (a, ty) = self.lower(scope, &args[0], ctx)?;
            let Ty::Num(d) = ty else {
                return self.fail(
                    args[0].span,
                    "E0303",
                    &format!("`{name}` takes a number"),
                    "a condition",
                );
            };
            let out = match f {
                Func1::Abs => d,
                Func1::Sign => Some(Dim::NONE),
                Func1::Sqrt => match d.map(|d| (d, d.sqrt())) {
                    Some((d, None)) => {
                        return self.fail(
                            args[0].span,
                            "E0301",
                            &format!("the square root of {d} has no unit"),
                            "argument",
                        )
                    }
                    Some((_, s)) => s,
                    None => None,
                },
                _ => {
                    if let Some(d) = d.filter(|d| !d.is_none()) {
                        return self.fail(
                            args[0].span,
                            "E0301",
                            &format!("`{name}` needs a dimensionless argument, this is in {d}"),
                            "argument",
                        );
                    }
                    Some(Dim::NONE)
                }
            };
            return Some((self.pool.f1(f, a), Ty::Num(out)));
        }
        let f2 = match name {
            "atan2" => Some(Func2::Atan2),
            "min" => Some(Func2::Min),
            "max" => Some(Func2::Max),
            "gaussian" => Some(Func2::Gaussian),
            _ => None,
        };
        if let Some(f) = f2 {
            arity(2, self)?;
            let (a, at) = self.lower(scope, &args[0], ctx)?;
            let (b, bt) = self.lower(scope, &args[1], ctx)?;
            let ty = self.unify(
                at,
                bt,
                args[0].span,
                args[1].span,
                &format!("the arguments of `{name}`"),
            )?;
            let ty = if matches!(f, Func2::Atan2 | Func2::Gaussian) {
                Ty::Num(Some(Dim::NONE))
            } else {
                ty
            };
            return Some((self.pool.f2(f, a, b), ty));
        }
        self.fail(
            name_span,
            "E0217",
            &format!("unknown function `{name}`"),
            "not a built-in function",
        )
    }

    fn lower_path(&mut self, scope: InstId, path: &Path, ctx: Ctx) -> Option<(ExprId, Ty)> {
        let mut cur = scope;
        let parts = &path.parts;
        for (i, part) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let member = self.inst(cur).members.get(part.name.as_str());
            match member {
                None if i == 0 && last && part.name == "time" => {
                    if ctx.params_only {
                        return self.fail(path.span, "E0207", "a parameter cannot depend on `time`", "here");
                    }
                    let s = units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE);
                    return Some((self.pool.time(), Ty::Num(Some(s))));
                }
                None if i == 0 && last && part.name == "pi" => {
                    return Some((self.pool.constant(std::f64::consts::PI), Ty::Num(Some(Dim::NONE))));
                }
                None => {
                    let owner = if i == 0 {
                        format!("in `{}`", self.inst(cur).decl.name.name)
                    } else {
                        format!("in `{}` ({})", self.inst_name(cur), self.inst(cur).decl.name.name)
                    };
                    let help = self.member_help(cur);
                    self.report(
                        Diagnostic::error("E0201", format!("unknown name `{}` {owner}", part.name))
                            .at(part.span, "not declared")
                            .with_help(help),
                    );
                    return None;
                }
                Some(Member::Param(p)) if last => {
                    let info = &self.params[p.0 as usize];
                    let ty = if info.boolean {
                        Ty::Bool
                    } else {
                        Ty::Num(Some(info.dim))
                    };
                    return Some((self.pool.param(p), ty));
                }
                Some(Member::Var(v, _)) if last => {
                    if ctx.params_only {
                        return self.fail(
                            path.span,
                            "E0207",
                            &format!(
                                "a parameter or start value cannot depend on the variable `{}`",
                                path.dotted()
                            ),
                            "a variable",
                        );
                    }
                    let dim = self.vars[v.0 as usize].dim;
                    return Some((self.pool.var(v), Ty::Num(Some(dim))));
                }
                Some(Member::Node(n)) if i + 2 == parts.len() => {
                    let field = &parts[i + 1];
                    let node = &self.nodes[n.0 as usize];
                    let domain = self.library.domain(&node.domain);
                    let found = domain.and_then(|d| {
                        let names = d.across.iter().chain(&d.through).map(|v| v.name.name.as_str());
                        let vars = node.across.iter().chain(&node.through);
                        names.zip(vars).find(|(nm, _)| *nm == field.name).map(|(_, &v)| v)
                    });
                    let Some(v) = found else {
                        return self.fail(
                            field.span,
                            "E0201",
                            &format!("a {} node has no variable `{}`", node.domain, field.name),
                            "unknown",
                        );
                    };
                    if ctx.params_only {
                        return self.fail(
                            path.span,
                            "E0207",
                            "a parameter cannot depend on a node variable",
                            "a variable",
                        );
                    }
                    let dim = self.vars[v.0 as usize].dim;
                    return Some((self.pool.var(v), Ty::Num(Some(dim))));
                }
                Some(Member::Instance(child)) if !last => cur = child,
                Some(Member::Broken) => return None,
                Some(_) => {
                    let what = match member {
                        Some(Member::Node(_)) => "a node; name one of its variables, like `p.v`",
                        Some(Member::Instance(_)) => "a component, not a value",
                        _ => "a value and has no members",
                    };
                    return self.fail(path.span, "E0201", &format!("`{}` is {what}", path.dotted()), "here");
                }
            }
        }
        None
    }

    fn resolve_end(&mut self, scope: InstId, path: &Path) -> Option<End> {
        let parts = &path.parts;
        let lookup = |this: &Self, inst: InstId, name: &str| this.inst(inst).members.get(name);
        let (member, side) = match parts.len() {
            1 => (lookup(self, scope, &parts[0].name), Side::Inside),
            2 => match lookup(self, scope, &parts[0].name) {
                Some(Member::Instance(child)) => (lookup(self, child, &parts[1].name), Side::Outside),
                _ => (None, Side::Outside),
            },
            _ => (None, Side::Outside),
        };
        if parts.len() <= 2 && matches!(lookup(self, scope, &parts[0].name), Some(Member::Broken)) {
            return None;
        }
        match member {
            Some(Member::Node(n)) => Some(End::Node(n, side)),
            Some(Member::Var(v, role)) if role != Role::Local => Some(End::Signal(v, side, role)),
            _ => self.fail(
                path.span,
                "E0209",
                &format!("`{}` is not a node or signal port", path.dotted()),
                "connect takes nodes (`r.p`) or inputs and outputs (`pid.y`) of this component or its parts",
            ),
        }
    }

    /// Turns the collected `connect` statements into equations: across variables equal,
    /// through variables summing to zero (outside ends count positive, inside ends
    /// negative), signals equal to their one driver. Unconnected node ends get zero flow.
    fn connect_all(&mut self) {
        let n_nodes = self.nodes.len();
        let mut node_sets = UnionFind::new(2 * n_nodes);
        let mut node_span: Vec<Option<(Span, InstId)>> = vec![None; 2 * n_nodes];
        // Two ends per variable, made at the first signal connection: a model of
        // physical nodes only has none, and a million variables.
        let n_vars = self.vars.len();
        let mut signals: Option<(UnionFind, SignalSpans)> = None;
        let connects = std::mem::take(&mut self.connects);
        for &(c, scope) in &connects {
            let ends: Vec<End> = c.ends.iter().filter_map(|p| self.resolve_end(scope, p)).collect();
            if ends.len() != c.ends.len() {
                continue;
            }
            if ends.len() < 2 {
                self.report(Diagnostic::error("E0209", "`connect` needs at least two ends").at(c.span, "only one end"));
                continue;
            }
            let key = |e: &End| match *e {
                End::Node(n, s) => (true, 2 * n.0 as usize + usize::from(s == Side::Inside)),
                End::Signal(v, s, _) => (false, 2 * v.0 as usize + usize::from(s == Side::Inside)),
            };
            let first = key(&ends[0]);
            for (end, path) in ends.iter().zip(&c.ends) {
                let k = key(end);
                if k.0 != first.0 {
                    self.report(
                        Diagnostic::error("E0209", "cannot connect a node with a signal port")
                            .at(path.span, "this end")
                            .with_label(c.ends[0].span, "is not the same kind as this one"),
                    );
                    break;
                }
                match end {
                    End::Node(n, _) => {
                        let (a, b) = (&self.nodes[n.0 as usize].domain, &self.nodes[first.1 / 2].domain);
                        if a != b {
                            self.report(
                                Diagnostic::error("E0209", format!("cannot connect a {a} node with a {b} node"))
                                    .at(path.span, format!("{a}"))
                                    .with_label(c.ends[0].span, format!("{b}")),
                            );
                            break;
                        }
                        node_sets.union(first.1, k.1);
                        node_span[k.1] = Some((c.span, scope));
                    }
                    End::Signal(v, _, role) => {
                        let (a, b) = (self.vars[v.0 as usize].dim, self.vars[first.1 / 2].dim);
                        // Plain `Real` signals carry SI values of any quantity.
                        if a != b && !a.is_none() && !b.is_none() {
                            self.report(
                                Diagnostic::error(
                                    "E0231",
                                    format!("unit mismatch: cannot connect a signal in {a} with a signal in {b}"),
                                )
                                .at(path.span, format!("in {a}"))
                                .with_label(c.ends[0].span, format!("in {b}")),
                            );
                            break;
                        }
                        let (sets, spans) =
                            signals.get_or_insert_with(|| (UnionFind::new(2 * n_vars), vec![None; 2 * n_vars]));
                        sets.union(first.1, k.1);
                        spans[k.1] = Some((c.span, scope, *role));
                    }
                }
            }
        }
        self.node_equations(&mut node_sets, &node_span);
        if let Some((sets, spans)) = &mut signals {
            self.signal_equations(sets, spans);
        }
        // Inputs of parts left unconnected must be set by an equation of the parent;
        // if none does, the balance check names them.
        let connected = |v: VarId| {
            signals
                .as_ref()
                .is_some_and(|(_, spans)| spans[2 * v.0 as usize].is_some())
        };
        self.unconnected_inputs = self.instances[1..]
            .iter()
            .flat_map(|inst| {
                inst.members.iter().filter_map(|(_, member)| match member {
                    Member::Var(v, Role::Input) if !connected(v) => Some(v),
                    _ => None,
                })
            })
            .collect();
    }

    fn node_equations(&mut self, sets: &mut UnionFind, spans: &[Option<(Span, InstId)>]) {
        for members in &sets.groups(spans.iter().map(Option::is_some)) {
            let Some((span, scope)) = spans[members[0]] else {
                continue;
            };
            let origin = self.inst(scope).origin.clone();
            let first = &self.nodes[members[0] / 2];
            let first_across = first.across.clone();
            let n_through = first.through.len();
            let mut eqs = Vec::new();
            for &m in &members[1..] {
                for (a, &b) in first_across.iter().zip(&self.nodes[m / 2].across) {
                    let (ea, eb) = (self.pool.var(*a), self.pool.var(b));
                    eqs.push(self.pool.sub(ea, eb));
                }
            }
            for t in 0..n_through {
                let mut sum = self.pool.constant(0.0);
                for &m in members {
                    let v = self.pool.var(self.nodes[m / 2].through[t]);
                    sum = if m % 2 == 1 {
                        self.pool.sub(sum, v)
                    } else {
                        self.pool.add(sum, v)
                    };
                }
                eqs.push(sum);
            }
            self.inst_mut(scope).equations += eqs.len();
            for residual in eqs {
                self.equations.push(FlatEquation {
                    residual,
                    span,
                    origin: origin.clone(),
                });
            }
        }
        // Ends seen from outside that no `connect` names carry no flow.
        for (n, node) in self.nodes.iter().enumerate() {
            if spans[2 * n].is_some() {
                continue;
            }
            let scope = self.instances[node.owner.0 as usize].parent.unwrap_or(node.owner);
            let origin = self.instances[node.owner.0 as usize].origin.clone();
            for &t in &node.through {
                let residual = self.pool.var(t);
                self.equations.push(FlatEquation {
                    residual,
                    span: node.span,
                    origin: origin.clone(),
                });
                self.instances[scope.0 as usize].equations += 1;
            }
        }
    }

    fn signal_equations(&mut self, sets: &mut UnionFind, spans: &SignalSpans) {
        for members in &sets.groups(spans.iter().map(Option::is_some)) {
            let Some((span, scope, _)) = spans[members[0]] else {
                continue;
            };
            // A driver is an output seen from outside or an input seen from inside.
            let drivers: Vec<usize> = members
                .iter()
                .copied()
                .filter(|&k| {
                    let role = spans[k].map(|s| s.2);
                    (k % 2 == 0 && role == Some(Role::Output)) || (k % 2 == 1 && role == Some(Role::Input))
                })
                .collect();
            if drivers.len() != 1 {
                let names: Vec<String> = members.iter().map(|&k| self.vars[k / 2].name.clone()).collect();
                let message = if drivers.is_empty() {
                    format!("these signals have no source: {}", names.join(", "))
                } else {
                    format!("these signals have {} sources: {}", drivers.len(), names.join(", "))
                };
                self.report(
                    Diagnostic::error("E0210", message)
                        .at(span, "connected here")
                        .with_help("connect exactly one output (or the enclosing component's input) to inputs"),
                );
                continue;
            }
            let driver = self.pool.var(VarId((drivers[0] / 2) as u32));
            let origin = self.inst(scope).origin.clone();
            for &k in members.iter().filter(|&&k| k != drivers[0]) {
                let sink = self.pool.var(VarId((k / 2) as u32));
                let residual = self.pool.sub(sink, driver);
                self.equations.push(FlatEquation {
                    residual,
                    span,
                    origin: origin.clone(),
                });
                self.inst_mut(scope).equations += 1;
            }
        }
    }

    fn experiment(&mut self, decl: &'a ComponentDecl, top: InstId) -> Experiment {
        let mut exp = Experiment::default();
        let Some(section) = &decl.experiment else { return exp };
        let seconds = units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE);
        for s in &section.settings {
            if s.name.name == "solver" {
                match &s.value.kind {
                    ExprKind::Path(path) if path.parts.len() == 1 => {
                        let name = &path.parts[0].name;
                        let name = match name.strip_prefix("erk_") {
                            Some(table) => format!("erk:{table}"),
                            None => name.replace('_', "-"),
                        };
                        exp.solver = Some((name, s.value.span));
                    }
                    _ => self.report(
                        Diagnostic::error("E0218", "the solver is a name, e.g. `solver = dopri5`")
                            .at(s.value.span, "not a solver name"),
                    ),
                }
                continue;
            }
            let Some((value, ty)) = self.lower(
                top,
                &s.value,
                Ctx {
                    params_only: true,
                    no_event: true,
                },
            ) else {
                continue;
            };
            let Some(v) = self.pool.as_const(value) else {
                self.report(
                    Diagnostic::error("E0218", "experiment settings must be constants")
                        .at(s.value.span, "not a constant"),
                );
                continue;
            };
            let want = if s.name.name == "tolerance" { Dim::NONE } else { seconds };
            // The absolute tolerance is in the units of each unknown: a plain number.
            let want = if s.name.name == "atol" { Dim::NONE } else { want };
            if let Ty::Num(Some(d)) = ty {
                if d != want {
                    self.report(
                        Diagnostic::error(
                            "E0301",
                            format!("unit mismatch: `{}` is in {want}, the value is in {d}", s.name.name),
                        )
                        .at(s.value.span, format!("{d}")),
                    );
                    continue;
                }
            }
            match s.name.name.as_str() {
                "start" => exp.start = v,
                "stop" => exp.stop = v,
                "tolerance" => exp.tolerance = v,
                "atol" => exp.atol = Some(v),
                "interval" => exp.interval = Some(v),
                "step" => exp.step = Some(v),
                other => self.report(
                    Diagnostic::error("E0218", format!("unknown experiment setting `{other}`"))
                        .at(s.name.span, "unknown")
                        .with_help("the settings are start, stop, tolerance, atol, interval, solver and step"),
                ),
            }
        }
        exp
    }

    /// Compares equations with unknowns for the whole model and, when they differ,
    /// per component instance, so the message points at the part that is off.
    fn check_balance(&mut self, top: InstId) {
        if !self.diags.is_empty() {
            return;
        }
        let unknowns = self.vars.len();
        let equations = self.equations.len() + self.when_assigned.iter().filter(|&&a| a).count();
        if unknowns == equations {
            return;
        }
        let mut local_unknowns = vec![0usize; self.instances.len()];
        for (i, inst) in self.instances.iter().enumerate() {
            for (_, member) in inst.members.iter() {
                match member {
                    Member::Var(_, Role::Local | Role::Output) => local_unknowns[i] += 1,
                    Member::Var(_, Role::Input) => local_unknowns[inst.parent.map_or(i, |p| p.0 as usize)] += 1,
                    Member::Node(n) => {
                        let node = &self.nodes[n.0 as usize];
                        local_unknowns[i] += node.across.len();
                        local_unknowns[inst.parent.map_or(i, |p| p.0 as usize)] += node.through.len();
                    }
                    _ => {}
                }
            }
        }
        let kind = if equations > unknowns {
            "over-determined"
        } else {
            "under-determined"
        };
        let model = self.inst(top).decl.name.name.clone();
        let mut d = Diagnostic::error(
            "E0401",
            format!("model `{model}` is {kind}: {equations} equations for {unknowns} unknowns"),
        );
        let mut first = true;
        for (i, inst) in self.instances.iter().enumerate() {
            let (e, u) = (inst.equations, local_unknowns[i]);
            if e == u {
                continue;
            }
            let name = if inst.prefix.is_empty() {
                model.clone()
            } else {
                inst.prefix.trim_end_matches('.').to_string()
            };
            let label = format!("`{name}` ({}) has {e} equations for {u} unknowns", inst.decl.name.name);
            d = if first {
                d.at(inst.span, label)
            } else {
                d.with_label(inst.span, label)
            };
            first = false;
            if inst.decl.name.span != inst.span {
                d = d.with_label(inst.decl.name.span, format!("`{}` declared here", inst.decl.name.name));
            }
        }
        if first {
            d = d.at(self.inst(top).span, "in this model");
        }
        if !self.unconnected_inputs.is_empty() {
            let names: Vec<&str> = self
                .unconnected_inputs
                .iter()
                .take(8)
                .map(|v| self.vars[v.0 as usize].name.as_str())
                .collect();
            d = d.with_note(format!("inputs not connected to any output: {}", names.join(", ")));
        }
        d = d.with_note("each component needs one equation per variable it declares, counting node across variables but not node through variables (those are set by connections)");
        self.report(d);
    }
}

/// Disjoint sets over `0..n`, for connection sets.
/// Where each signal end (two per variable: seen from outside, from inside) was
/// connected, by which instance, and its role there.
type SignalSpans = Vec<Option<(Span, InstId, Role)>>;

pub(crate) struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// The sets of the elements `used` marks, each in first-seen order, the sets in
    /// the order of their first element: deterministic, whatever the hashing.
    pub(crate) fn groups(&mut self, used: impl Iterator<Item = bool>) -> Vec<Vec<usize>> {
        let mut index: HashMap<usize, usize> = HashMap::default();
        let mut out: Vec<Vec<usize>> = Vec::new();
        for (k, used) in used.enumerate() {
            if used {
                let root = self.find(k);
                let slot = *index.entry(root).or_insert_with(|| {
                    out.push(Vec::new());
                    out.len() - 1
                });
                out[slot].push(k);
            }
        }
        out
    }

    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[rb.max(ra)] = rb.min(ra);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lookups, duplicates and order, below and above the size where the map starts.
    #[test]
    fn members_are_found_and_kept_in_order_at_any_size() {
        let names: Vec<String> = (0..3 * Members::FEW).map(|i| format!("m{i}")).collect();
        let mut members = Members::default();
        for (i, name) in names.iter().enumerate() {
            assert!(members.insert(name, Member::Param(ParamId(i as u32))));
            assert!(
                !members.insert(&names[i / 2], Member::Broken),
                "{} is taken",
                names[i / 2]
            );
            members.insert(&names[i / 2], Member::Param(ParamId((i / 2) as u32)));
            for (j, known) in names.iter().enumerate().take(i + 1) {
                assert!(matches!(members.get(known), Some(Member::Param(p)) if p.0 == j as u32));
            }
            assert!(members.get("absent").is_none());
        }
        let order: Vec<&str> = members.iter().map(|(name, _)| name).collect();
        assert_eq!(order, names.iter().map(String::as_str).collect::<Vec<_>>());
    }
}
