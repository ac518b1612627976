//! Instantiation, the first pass: the instance tree of a model built from the
//! declarations, each element becoming a parameter, variable, node, table or child
//! instance, with the parts of `extends` bases merged in and cycles refused. The
//! tree is counted first (`Census`) so that the flat arrays are allocated once.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::{ComponentDecl, Connect, ConnectFor, DomainDecl, Element, Equation, Ident, Modifier, TypeRef};
use ehac_dsl::units::{self, Dim};
use ehac_dsl::{Diagnostic, Span};

use super::modifiers::{Job, PendingMod};
use super::{Flattener, InstId, Instance, Member, Members, NodeId, NodeInst, Role, TableFn};
use crate::expr::{ParamId, VarId};
use crate::flat::{FlatParam, FlatVar, StateSelect};
use crate::library::{Found, Library};

/// The component `name` names where it is written, if it names one (errors are
/// reported when instantiating).
fn found<T>(found: Found<'_, T>) -> Option<&T> {
    match found {
        Found::Decl(d) => Some(d),
        Found::Missing | Found::Error(_) => None,
    }
}

/// The size of a component's instance tree, counted on the declarations before
/// instantiating, so that the flat arrays are allocated once at their final size:
/// growing them by doubling was a tenth of flattening a 100 000-stage ladder.
#[derive(Clone, Copy, Default)]
pub(super) struct Census {
    pub(super) instances: usize,
    params: usize,
    pub(super) vars: usize,
    nodes: usize,
    /// Equations and connections as written, one job each.
    statements: usize,
}

impl Census {
    /// `open` holds the declarations being counted: a component that contains
    /// itself counts once (instantiating it reports the cycle).
    pub(super) fn of<'l>(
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
            statements: decl.equations.len()
                + decl.initial_equations.len()
                + decl.connections.len()
                + decl.connect_loops.len(),
            ..Census::default()
        };
        let bases = decl
            .extends
            .iter()
            .filter_map(|e| found(library.find_component(&e.base)));
        for base in bases {
            // A base adds its parts and elements, not an instance of its own.
            let b = Census::of(library, base, memo, open);
            c.add(Census {
                instances: b.instances.saturating_sub(1),
                ..b
            });
        }
        // An array sized by a number counts its elements; one sized by a
        // structural parameter counts one here, and instantiating it checks the rest.
        for element in &decl.elements {
            let (element, times) = match element {
                Element::Array(a) => (&*a.element, literal_size(&a.size)),
                e => (e, 1),
            };
            let mut e = Census::default();
            match element {
                Element::Parameter(_) => e.params += 1,
                Element::Variable(_) | Element::Port(_) => e.vars += 1,
                Element::Node(n) => {
                    e.nodes += 1;
                    e.vars += found(library.find_domain(&n.domain)).map_or(0, |d| d.across.len() + d.through.len());
                }
                Element::Instance(i) => {
                    if let Some(child) = found(library.find_component(&i.component)) {
                        e.add(Census::of(library, child, memo, open));
                    }
                }
                Element::Table(_) | Element::Array(_) => {}
            }
            c.add(e.times(times));
        }
        open.pop();
        memo.insert(key, c);
        c
    }

    /// `n` copies: what an array of `n` elements of this component adds.
    pub(super) fn times(self, n: usize) -> Census {
        Census {
            instances: self.instances.saturating_mul(n),
            params: self.params.saturating_mul(n),
            vars: self.vars.saturating_mul(n),
            nodes: self.nodes.saturating_mul(n),
            statements: self.statements.saturating_mul(n),
        }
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

/// The size of an array written as a plain number (`x[100]`), else 1.
fn literal_size(size: &ehac_dsl::ast::Expr) -> usize {
    match size.kind {
        ehac_dsl::ast::ExprKind::Number { value, unit: None } if value >= 0.0 && value.is_finite() => {
            value.min(usize::MAX as f64) as usize
        }
        _ => 1,
    }
}

/// Parts of a component gathered through its `extends` chain, bases first.
#[derive(Default)]
struct Parts<'a> {
    elements: Vec<&'a Element>,
    equations: Vec<&'a Equation>,
    initial_equations: Vec<&'a Equation>,
    connections: Vec<&'a Connect>,
    connect_loops: Vec<&'a ConnectFor>,
    extends_mods: Vec<&'a Modifier>,
}

impl<'a> Flattener<'a> {
    pub(super) fn reserve(&mut self, c: Census) {
        self.instances.reserve(c.instances);
        self.params.reserve(c.params);
        self.vars.reserve(c.vars);
        self.nodes.reserve(c.nodes);
        self.jobs.reserve(c.statements + c.params);
        // A balanced model has an equation per variable.
        self.equations.reserve(c.vars);
    }

    /// The component `name` names where it is written; `None` when it names none
    /// (reported).
    fn component_named(&mut self, name: &Ident) -> Option<&'a ComponentDecl> {
        match self.library.find_component(name) {
            Found::Decl(c) => Some(c),
            Found::Missing => self.report_none(self.unknown_component(&name.name, name.span)),
            Found::Error(d) => self.report_none(d),
        }
    }

    fn domain_named(&mut self, name: &Ident) -> Option<&'a DomainDecl> {
        match self.library.find_domain(name) {
            Found::Decl(d) => Some(d),
            Found::Missing => self.report_none(
                Diagnostic::error("E0202", format!("unknown domain `{}`", name.name))
                    .at(name.span, "not found in any library"),
            ),
            Found::Error(d) => self.report_none(d),
        }
    }

    fn report_none<T>(&mut self, d: Diagnostic) -> Option<T> {
        self.report(d);
        None
    }

    fn collect_parts(&mut self, decl: &'a ComponentDecl, parts: &mut Parts<'a>, stack: &mut Vec<*const ComponentDecl>) {
        stack.push(decl);
        for ext in &decl.extends {
            parts.extends_mods.extend(ext.modifiers.iter());
            let Some(base) = self.component_named(&ext.base) else {
                continue;
            };
            if stack.contains(&(base as *const ComponentDecl)) {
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
        parts.connect_loops.extend(decl.connect_loops.iter());
    }

    pub(super) fn instantiate(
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
            element: None,
        }));
        let mut used = vec![false; mods.len()];
        // Conditional parts last, so that their conditions can read every
        // parameter of the component.
        let conditional = |e: &&&Element| matches!(e, Element::Instance(i) if i.condition.is_some());
        for &element in parts.elements.iter().filter(|e| !conditional(e)) {
            self.add_element(id, element, &mods, &mut used);
        }
        for &element in parts.elements.iter().filter(conditional) {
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
        for lp in parts.connect_loops {
            self.jobs.push(Job::ConnectFor { lp, scope: id });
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

    pub(super) fn declare(&mut self, id: InstId, name: &'a str, span: Span, member: Member) {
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

    fn add_element(&mut self, id: InstId, element: &'a Element, mods: &[PendingMod<'a>], used: &mut [bool]) {
        if let Element::Array(array) = element {
            return self.add_array(id, array, mods, used);
        }
        let name = super::arrays::element_ident(element);
        let member = self.new_element(id, element, None, mods, used);
        self.declare(id, &name.name, name.span, member.unwrap_or(Member::Broken));
    }

    /// Makes one element: the declaration itself, or (with `index`) element
    /// `index` of an array, named `x[index]`. The caller declares its member.
    pub(super) fn new_element(
        &mut self,
        id: InstId,
        element: &'a Element,
        index: Option<usize>,
        mods: &[PendingMod<'a>],
        used: &mut [bool],
    ) -> Option<Member> {
        let ident = super::arrays::element_ident(element);
        let label = match index {
            Some(k) => std::borrow::Cow::Owned(format!("{}[{k}]", ident.name)),
            None => std::borrow::Cow::Borrowed(ident.name.as_str()),
        };
        match element {
            Element::Array(_) => {
                self.report(
                    Diagnostic::error("E0240", "arrays of arrays are not supported")
                        .at(ident.span, "an array of arrays"),
                );
                None
            }
            Element::Parameter(p) => {
                let name = &p.name.name;
                let mine = Self::take_mods(mods, used, name);
                let dim = self.type_dim(p.ty.as_ref());
                let param = ParamId(self.params.len() as u32);
                let nan = self.pool.constant(f64::NAN);
                let boolean = matches!(&p.ty, Some(TypeRef::Quantity(q)) if q.name == "Boolean");
                let full = self.full_name(id, &label);
                self.params.push(FlatParam {
                    name: full,
                    dim,
                    value: nan,
                    structural: p.structural,
                    boolean,
                    span: p.name.span,
                });
                let mut value = p.default.as_ref().map(|e| (e, id));
                let mut element = self.declaring;
                for m in mine.iter().rev() {
                    if m.rest() == 1 {
                        value = Some((&m.modifier.value, m.scope));
                        element = self.declaring.or(m.element);
                    } else {
                        self.attribute_error(m, "a parameter has no attributes");
                    }
                }
                if p.structural {
                    let full = &self.params[param.0 as usize].name;
                    if let Some(given) = self.structural_override(&full.clone(), boolean) {
                        value = Some((given, id));
                        element = None;
                    }
                    if let Some(source) = value {
                        self.structural_sources.insert(param, source);
                    }
                }
                match value {
                    Some((expr, scope)) => self.push_job(Job::ParamValue { param, expr, scope }, element),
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
                Some(Member::Param(param))
            }
            Element::Variable(v) => {
                let var = self.new_var(id, &label, v.ty.as_ref(), v.name.span);
                self.vars[var.0 as usize].discrete = v.discrete;
                self.attributes(id, var, &v.attributes, mods, used, &v.name.name);
                Some(Member::Var(var, Role::Local))
            }
            Element::Port(port) => {
                let var = self.new_var(id, &label, port.ty.as_ref(), port.name.span);
                let role = match port.direction {
                    ehac_dsl::ast::Direction::Input => Role::Input,
                    ehac_dsl::ast::Direction::Output => Role::Output,
                };
                self.attributes(id, var, &port.attributes, mods, used, &port.name.name);
                Some(Member::Var(var, role))
            }
            Element::Node(n) => {
                for m in Self::take_mods(mods, used, &n.name.name) {
                    self.attribute_error(&m, "a node cannot be modified");
                }
                let Some(domain) = self.domain_named(&n.domain) else {
                    return None;
                };
                let node = NodeId(self.nodes.len() as u32);
                let mut across = Vec::new();
                let mut through = Vec::new();
                for (list, out) in [(&domain.across, &mut across), (&domain.through, &mut through)] {
                    for dv in list {
                        let full = [&label, ".", dv.name.name.as_str()].concat();
                        let dim = self.type_dim(Some(&dv.ty));
                        out.push(self.push_var(id, &full, dim, n.name.span));
                    }
                }
                self.nodes.push(NodeInst {
                    owner: id,
                    across,
                    through,
                    domain,
                    span: n.name.span,
                });
                Some(Member::Node(node))
            }
            Element::Table(t) => {
                for m in Self::take_mods(mods, used, &t.name.name) {
                    self.attribute_error(&m, "a table cannot be modified");
                }
                self.table_fn(t).map(Member::Table)
            }
            Element::Instance(inst) => {
                // The element of an instance array goes to its own modifiers, not
                // to the declarations inside it.
                let element = self.declaring.take();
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
                let outer = child_mods.len();
                child_mods.extend(inst.modifiers.iter().map(|m| PendingMod {
                    modifier: m,
                    depth: 0,
                    scope: id,
                    element,
                }));
                let Some(declared) = self.component_named(&inst.component) else {
                    self.redeclares.remove(&(id, name.as_str()));
                    return None;
                };
                let decl = self.variant(id, inst, declared, &mut child_mods, outer)?;
                if let Some(cond) = &inst.condition {
                    if !self.condition_holds(id, cond)? {
                        return Some(Member::Absent(cond.span));
                    }
                }
                if self.is_inside(id, decl) {
                    self.report(
                        Diagnostic::error("E0213", format!("`{}` contains an instance of itself", decl.name.name))
                            .at(inst.component.span, "instantiated inside itself")
                            .with_help("a component cannot contain itself, directly or through its parts"),
                    );
                    return None;
                }
                let prefix = [&self.full_name(id, &label), "."].concat();
                self.expect_redeclares(id, inst);
                let child = self.instantiate(decl, prefix, Some(id), inst.name.span, child_mods);
                self.unused_redeclares(child, inst);
                Some(Member::Instance(child))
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
            hidden: false,
            span,
        });
        var
    }
}
