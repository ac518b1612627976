//! Arrays and `for` loops, expanded while flattening into the flat model the same
//! declarations and equations written out element by element would give: no text
//! is built and nothing is parsed again per element.
//!
//! - An array declaration (`variable x[N]`, `seg[N] = Segment()`) makes `N`
//!   elements named `x[1]` .. `x[N]` and one member `x` holding them. Its size,
//!   like every subscript and loop range, is evaluated at compile time from
//!   numbers, loop variables and `structural` parameters.
//! - A subscripted name (`x[i + 1]`, `seg[2].p.v`) picks its element; an
//!   unsubscripted array or a slice (`x[2:N]`) stands for its elements one by one
//!   in an array equation (`der(x) = v`, one equation per element) and in the
//!   reductions `sum`, `product`, `min` and `max`, which also take a generator
//!   (`sum(x[i]^2 for i in 1:N)`).
//! - `for` equations and connections are run once per value of their variable,
//!   which names a plain number in their body.

use ehac_dsl::ast::{
    ArrayDecl, BinaryOp, ConnectFor, Element, Equation, Expr, ExprKind, ForHead, Path, SubscriptKind, UnaryOp,
};
use ehac_dsl::units::Dim;
use ehac_dsl::{Diagnostic, Span};

use super::instantiate::Census;
use super::modifiers::PendingMod;
use super::{max_instances, Ctx, Flattener, InstId, Member, Ty, MAX_INSTANCES_VAR};
use crate::expr::{ExprId, Func2, Node, ParamId};

/// How deep structural parameters may refer to each other while a size is evaluated.
const MAX_STRUCTURAL_DEPTH: usize = 256;

#[derive(Clone, Copy)]
enum Reduction {
    Sum,
    Product,
    Min,
    Max,
}

impl<'a> Flattener<'a> {
    /// Declares the elements of an array and the array member that holds them.
    pub(super) fn add_array(&mut self, id: InstId, array: &'a ArrayDecl, mods: &[PendingMod<'a>], used: &mut [bool]) {
        let name = element_ident(&array.element);
        let Some(size) = self.array_size(id, array) else {
            self.declare(id, &name.name, name.span, Member::Broken);
            return;
        };
        if let Element::Instance(inst) = &*array.element {
            if let Some(decl) = self.library.component(&inst.component.name) {
                let each = Census::of(self.library, decl, &mut Default::default(), &mut Vec::new());
                let total = self.instances.len().saturating_add(size.saturating_mul(each.instances));
                if total > max_instances() {
                    self.report(
                        Diagnostic::error(
                            "E0230",
                            format!(
                                "the array `{}` makes {total} component instances, more than the limit of {}",
                                name.name,
                                max_instances()
                            ),
                        )
                        .at(array.size.span, format!("{size} elements"))
                        .with_help(format!("set {MAX_INSTANCES_VAR} to raise the limit")),
                    );
                    self.declare(id, &name.name, name.span, Member::Broken);
                    return;
                }
                self.reserve(each.times(size));
            }
        }
        // An element of an array of instances weighs its instances and variables
        // (arrays inside it sized by numbers included), so that nested arrays
        // are refused before they are built.
        let each = match &*array.element {
            Element::Instance(inst) => self.library.component(&inst.component.name).map_or(1, |decl| {
                let c = Census::of(self.library, decl, &mut Default::default(), &mut Vec::new());
                c.instances.saturating_add(c.vars)
            }),
            _ => 1,
        };
        if !self.expand(size.saturating_mul(each), array.size.span) {
            self.declare(id, &name.name, name.span, Member::Broken);
            return;
        }
        if !self.array_values_fit(array, mods, size) {
            self.declare(id, &name.name, name.span, Member::Broken);
            return;
        }
        let mut elements = Vec::with_capacity(size);
        for k in 1..=size {
            self.declaring = Some((k - 1, size));
            let member = self.new_element(id, &array.element, Some(k), mods, used);
            elements.push(member.unwrap_or(Member::Broken));
        }
        self.declaring = None;
        let a = self.arrays.len() as u32;
        self.arrays.push(elements);
        self.declare(id, &name.name, name.span, Member::Array(a));
    }

    /// The size of an array declaration: a structural integer, at most the
    /// instance limit (a variable array of 10^12 elements must not be allocated).
    fn array_size(&mut self, id: InstId, array: &'a ArrayDecl) -> Option<usize> {
        let size = self.integer(id, &array.size, "an array size")?;
        if size < 0 {
            return self.fail(
                array.size.span,
                "E0247",
                &format!("an array size cannot be negative, this one is {size}"),
                "negative",
            );
        }
        if size as u64 > max_instances() as u64 {
            return self.fail(
                array.size.span,
                "E0230",
                &format!(
                    "an array of {size} elements is more than the limit of {}",
                    max_instances()
                ),
                &format!("set {MAX_INSTANCES_VAR} to raise the limit"),
            );
        }
        Some(size as usize)
    }

    /// Whether every array literal given to the declaration (default or modifier)
    /// has one value per element.
    fn array_values_fit(&mut self, array: &'a ArrayDecl, mods: &[PendingMod<'a>], size: usize) -> bool {
        let name = &element_ident(&array.element).name;
        let default = match &*array.element {
            Element::Parameter(p) => p.default.as_ref(),
            _ => None,
        };
        let given = mods
            .iter()
            .filter(|m| m.head() == Some(name.as_str()) && m.rest() == 1)
            .map(|m| &m.modifier.value);
        let mut fit = true;
        for value in default.into_iter().chain(given) {
            if let ExprKind::Array(items) = &value.kind {
                if items.len() != size {
                    self.report(
                        Diagnostic::error(
                            "E0242",
                            format!("`{name}` has {size} elements, this array has {} values", items.len()),
                        )
                        .at(value.span, format!("{} values", items.len()))
                        .with_label(array.size.span, format!("{size} elements")),
                    );
                    fit = false;
                }
            }
        }
        fit
    }

    /// `member`, found as part `part` of `path`, with that part's subscript applied:
    /// an array's element, or in an array equation the element being written.
    pub(super) fn pick(&mut self, scope: InstId, member: Member, path: &Path, part: usize) -> Option<Member> {
        let subscript = path.subscript(part);
        let name = &path.parts[part].name;
        let Member::Array(a) = member else {
            // A broken declaration was reported already; its uses stay silent.
            if let (Some(s), false) = (subscript, matches!(member, Member::Broken)) {
                return self.fail(
                    s.span,
                    "E0240",
                    &format!("`{name}` is not an array"),
                    "subscripted here",
                );
            }
            return Some(member);
        };
        let len = self.arrays[a as usize].len();
        let span = subscript.map_or(path.parts[part].span, |s| path.parts[part].span.to(s.span));
        let (first, n) = match subscript.map(|s| &s.kind) {
            Some(SubscriptKind::Index(e)) => {
                let k = self.index(scope, e, name, len)?;
                return Some(self.arrays[a as usize][k - 1]);
            }
            Some(SubscriptKind::Range(from, to)) => {
                let from = self.index(scope, from, name, len)?;
                let to = self.index(scope, to, name, len)?;
                (from, (to + 1).saturating_sub(from))
            }
            Some(SubscriptKind::All) | None => (1, len),
        };
        match self.element {
            Some((k, want)) if want == n => Some(self.arrays[a as usize][first - 1 + k]),
            Some((_, want)) => self.fail(
                span,
                "E0244",
                &format!("`{name}` has {n} elements here, the other arrays of this expression have {want}"),
                &format!("{n} elements"),
            ),
            None => {
                self.report(
                    Diagnostic::error("E0241", format!("`{name}` is an array of {n} elements, not a value"))
                        .at(span, "an array")
                        .with_help(format!(
                            "pick an element, as `{name}[1]`, or reduce the array, as `sum({name})`"
                        )),
                );
                None
            }
        }
    }

    /// The number of elements an expression stands for: `None` for a scalar, `n`
    /// where it reads unsubscripted arrays or slices of `n` elements (or an array
    /// literal). `Err` when the arrays in it do not agree (reported).
    pub(super) fn shape(&mut self, scope: InstId, e: &Expr) -> Result<Option<usize>, ()> {
        match &e.kind {
            ExprKind::Number { .. } | ExprKind::Bool(_) | ExprKind::Generator { .. } => Ok(None),
            ExprKind::Array(items) => Ok(Some(items.len())),
            ExprKind::Path(path) => self.path_shape(scope, path),
            ExprKind::Unary { operand, .. } => self.shape(scope, operand),
            ExprKind::Binary { op, lhs, rhs } => {
                let (a, b) = (self.shape(scope, lhs)?, self.shape(scope, rhs)?);
                let element_wise = matches!(op, BinaryOp::Add | BinaryOp::Sub);
                match (a, b) {
                    (Some(_), Some(_)) if !element_wise => {
                        self.report(
                            Diagnostic::error("E0244", "arrays are multiplied, divided or compared element by element only in a loop")
                                .at(e.span, "two arrays")
                                .with_help("write it for each element, as `for i in 1:N` ... `x[i] * y[i]`, or `sum(x[i] * y[i] for i in 1:N)`"),
                        );
                        Err(())
                    }
                    (Some(_), None) | (None, Some(_))
                        if !matches!(
                            op,
                            BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div | BinaryOp::Pow
                        ) =>
                    {
                        self.report(
                            Diagnostic::error("E0244", "an array cannot be compared or combined with a condition")
                                .at(e.span, "an array here")
                                .with_help("compare its elements in a `for` loop"),
                        );
                        Err(())
                    }
                    _ => self.same_shape(a, b, lhs.span, rhs.span),
                }
            }
            ExprKind::Call { function, args } => {
                if matches!(function.name.as_str(), "sum" | "product")
                    || (matches!(function.name.as_str(), "min" | "max") && args.len() == 1)
                {
                    return Ok(None);
                }
                let mut shape = None;
                let mut at = e.span;
                for arg in args {
                    let s = self.shape(scope, arg)?;
                    shape = self.same_shape(shape, s, at, arg.span)?;
                    if s.is_some() {
                        at = arg.span;
                    }
                }
                Ok(shape)
            }
            ExprKind::If { branches, otherwise } => {
                let mut shape = self.shape(scope, otherwise)?;
                for (condition, value) in branches {
                    if let Some(n) = self.shape(scope, condition)? {
                        self.report(
                            Diagnostic::error(
                                "E0244",
                                format!("an `if` condition is one condition, this one is an array of {n}"),
                            )
                            .at(condition.span, "an array"),
                        );
                        return Err(());
                    }
                    let s = self.shape(scope, value)?;
                    shape = self.same_shape(shape, s, otherwise.span, value.span)?;
                }
                Ok(shape)
            }
        }
    }

    fn same_shape(
        &mut self,
        a: Option<usize>,
        b: Option<usize>,
        a_span: Span,
        b_span: Span,
    ) -> Result<Option<usize>, ()> {
        match (a, b) {
            (Some(x), Some(y)) if x != y => {
                self.report(
                    Diagnostic::error("E0244", format!("arrays of {x} and {y} elements cannot be combined"))
                        .at(a_span, format!("{x} elements"))
                        .with_label(b_span, format!("{y} elements")),
                );
                Err(())
            }
            _ => Ok(a.or(b)),
        }
    }

    /// The number of elements a name stands for; names that are not found are left
    /// to the lowering, which reports them.
    fn path_shape(&mut self, scope: InstId, path: &Path) -> Result<Option<usize>, ()> {
        if self.loop_value(path).is_some() {
            return Ok(None);
        }
        let mut cur = scope;
        let mut shape = None;
        for (i, part) in path.parts.iter().enumerate() {
            let Some(mut member) = self.inst(cur).members.get(&part.name) else {
                return Ok(shape);
            };
            if let Member::Array(a) = member {
                let len = self.arrays[a as usize].len();
                let n = match path.subscript(i).map(|s| &s.kind) {
                    Some(SubscriptKind::Index(_)) => None,
                    Some(SubscriptKind::Range(from, to)) => {
                        let (Some(from), Some(to)) = (
                            self.index(scope, from, &part.name, len),
                            self.index(scope, to, &part.name, len),
                        ) else {
                            return Err(());
                        };
                        Some((to + 1).saturating_sub(from))
                    }
                    Some(SubscriptKind::All) | None => Some(len),
                };
                if let Some(n) = n {
                    if shape.is_some() {
                        return self
                            .fail(
                                path.span,
                                "E0244",
                                "a name can leave only one of its arrays unsubscripted",
                                "two arrays",
                            )
                            .ok_or(());
                    }
                    shape = Some(n);
                }
                match self.arrays[a as usize].first() {
                    Some(&first) => member = first,
                    None => return Ok(shape),
                }
            }
            match member {
                Member::Instance(child) => cur = child,
                _ => return Ok(shape),
            }
        }
        Ok(shape)
    }

    /// The value of a loop variable named by `path`, innermost loop first.
    pub(super) fn loop_value(&self, path: &Path) -> Option<i64> {
        if path.parts.len() != 1 || !path.subscripts.is_empty() {
            return None;
        }
        let name = path.parts[0].name.as_str();
        self.bindings.iter().rev().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }

    /// The number of elements of an equation `lhs = rhs`: `None` for a scalar
    /// equation. Both sides are arrays of one length, or one side is a number
    /// that every element equals (`x = 0`).
    pub(super) fn equation_shape(
        &mut self,
        eq: &Equation,
        scope: InstId,
        lhs: &Expr,
        rhs: &Expr,
    ) -> Result<Option<usize>, ()> {
        let (l, r) = (self.shape(scope, lhs)?, self.shape(scope, rhs)?);
        match (l, r) {
            (Some(a), Some(b)) if a != b => {
                self.report(
                    Diagnostic::error(
                        "E0244",
                        format!("the left side of this equation has {a} elements, the right side {b}"),
                    )
                    .at(eq.span, "arrays of different lengths")
                    .with_label(lhs.span, format!("{a} elements"))
                    .with_label(rhs.span, format!("{b} elements")),
                );
                Err(())
            }
            (Some(n), None) | (None, Some(n)) if !is_number(lhs) && !is_number(rhs) => {
                self.report(
                    Diagnostic::error(
                        "E0244",
                        format!("one side of this equation is an array of {n} elements, the other a single value"),
                    )
                    .at(eq.span, "an array and a value")
                    .with_help(
                        "write an equation per element in a `for` loop, or reduce the array with `sum`, `min` or `max`",
                    ),
                );
                Err(())
            }
            _ => Ok(l.or(r)),
        }
    }

    /// An array equation, `n` equations: one per element of its arrays.
    pub(super) fn array_equation(&mut self, eq: &'a Equation, scope: InstId, initial: bool, n: usize) {
        let errors = self.diags.0.len();
        for k in 0..n {
            self.element = Some((k, n));
            self.equation(eq, scope, initial);
            if self.diags.0.len() > errors {
                break;
            }
        }
        self.element = None;
    }

    /// `for i in a:b` over equations: the body once per value, the first error
    /// ending the loop (a wrong line in a loop of a million would say so once).
    pub(super) fn for_equations(&mut self, head: &'a ForHead, body: &'a [Equation], scope: InstId, initial: bool) {
        let Some((from, to)) = self.range(scope, head) else {
            return;
        };
        let errors = self.diags.0.len();
        for value in from..=to {
            self.bindings.push((&head.var.name, value));
            for eq in body {
                self.equation(eq, scope, initial);
            }
            self.bindings.pop();
            if self.diags.0.len() > errors {
                break;
            }
        }
    }

    /// `for i in a:b` over connections: each `connect` of the body is kept with
    /// the loop variables' values of its iteration, for `connect_all`.
    pub(super) fn connect_loop(&mut self, lp: &'a ConnectFor, scope: InstId) {
        let Some((from, to)) = self.range(scope, &lp.head) else {
            return;
        };
        let errors = self.diags.0.len();
        for value in from..=to {
            self.bindings.push((&lp.head.var.name, value));
            if !lp.connects.is_empty() {
                let set = self.binding_sets.len() as u32;
                self.binding_sets.push(self.bindings.clone());
                self.connects.extend(lp.connects.iter().map(|c| (c, scope, set)));
            }
            for inner in &lp.loops {
                self.connect_loop(inner, scope);
            }
            self.bindings.pop();
            if self.diags.0.len() > errors {
                break;
            }
        }
    }

    /// The bounds of a loop, both included; at most the instance limit of values.
    fn range(&mut self, scope: InstId, head: &ForHead) -> Option<(i64, i64)> {
        let from = self.integer(scope, &head.from, "a loop bound")?;
        let to = self.integer(scope, &head.to, "a loop bound")?;
        let count = to.saturating_sub(from).saturating_add(1);
        if count > 0 && !self.expand(count as usize, head.span) {
            return None;
        }
        if count > max_instances() as i64 {
            return self.fail(
                head.span,
                "E0230",
                &format!(
                    "this loop runs {count} times, more than the limit of {}",
                    max_instances()
                ),
                &format!("set {MAX_INSTANCES_VAR} to raise the limit"),
            );
        }
        Some((from, to))
    }

    /// Counts `n` more array elements or loop iterations; `false` (reported)
    /// when the total passes ten times the instance limit (an instance array's
    /// element counts its instances and variables).
    fn expand(&mut self, n: usize, span: Span) -> bool {
        self.expanded = self.expanded.saturating_add(n);
        let limit = max_instances().saturating_mul(10);
        if self.expanded <= limit {
            return true;
        }
        self.report(
            Diagnostic::error(
                "E0230",
                format!("the model's arrays and loops expand to more than the limit of {limit} elements"),
            )
            .at(span, "passes the limit here")
            .with_note("nested arrays and loops multiply")
            .with_help(format!(
                "the limit is ten times {MAX_INSTANCES_VAR}; set it to raise the limit"
            )),
        );
        false
    }

    /// An index into an array of `len` elements: an integer from 1 to `len`.
    fn index(&mut self, scope: InstId, e: &Expr, name: &str, len: usize) -> Option<usize> {
        let k = self.integer(scope, e, "an index")?;
        if k < 1 || k as u64 > len as u64 {
            self.report(
                Diagnostic::error(
                    "E0248",
                    format!("index {k} is out of range: `{name}` has {len} elements"),
                )
                .at(e.span, format!("index {k}"))
                .with_help(if len == 0 {
                    "the array is empty".to_string()
                } else {
                    format!("the indices of `{name}` run from 1 to {len}")
                }),
            );
            return None;
        }
        Some(k as usize)
    }

    /// A size, index or loop bound: an integer fixed at compile time.
    pub(super) fn integer(&mut self, scope: InstId, e: &Expr, what: &str) -> Option<i64> {
        let v = self.structural_value(scope, e, 0)?;
        if !v.is_finite() || v.fract() != 0.0 || v.abs() > 9.0e15 {
            return self.fail(
                e.span,
                "E0247",
                &format!("{what} must be an integer, this is {v}"),
                "not an integer",
            );
        }
        Some(v as i64)
    }

    /// The value of an expression of numbers, loop variables and structural
    /// parameters, evaluated now: array sizes are needed while the instance tree
    /// is built, before the parameters' values are lowered.
    fn structural_value(&mut self, scope: InstId, e: &Expr, depth: usize) -> Option<f64> {
        let not_fixed = |this: &mut Self, span: Span| {
            this.fail(
                span,
                "E0245",
                "this is not known at compile time",
                "sizes, indices and loop bounds are numbers, loop variables and structural parameters",
            )
        };
        match &e.kind {
            ExprKind::Number { value, unit: None } => Some(*value),
            ExprKind::Number { unit: Some(u), .. } => self.fail(
                u.span,
                "E0245",
                "sizes, indices and loop bounds are plain numbers",
                "a unit here",
            ),
            ExprKind::Path(path) => {
                if let Some(v) = self.loop_value(path) {
                    return Some(v as f64);
                }
                let anything = Ctx {
                    params_only: false,
                    no_event: true,
                };
                let saved = self.element.take();
                let found = self.lower_path(scope, path, anything);
                self.element = saved;
                let (node, _) = found?;
                match self.pool.node(node) {
                    Node::Param(p) => self.structural_param(p, path.span, depth),
                    Node::Const(_) => self.pool.as_const(node),
                    Node::Var(_) => self.fail(
                        path.span,
                        "E0245",
                        &format!(
                            "`{}` is a variable: sizes, indices and loop bounds are fixed at compile time",
                            path.dotted()
                        ),
                        "a variable",
                    ),
                    _ => not_fixed(self, e.span),
                }
            }
            ExprKind::Unary {
                op: UnaryOp::Neg,
                operand,
            } => Some(-self.structural_value(scope, operand, depth)?),
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.structural_value(scope, lhs, depth)?;
                let b = self.structural_value(scope, rhs, depth)?;
                match op {
                    BinaryOp::Add => Some(a + b),
                    BinaryOp::Sub => Some(a - b),
                    BinaryOp::Mul => Some(a * b),
                    BinaryOp::Div => Some(a / b),
                    BinaryOp::Pow => Some(a.powf(b)),
                    _ => not_fixed(self, e.span),
                }
            }
            ExprKind::Call { function, args } if args.len() == 2 && matches!(function.name.as_str(), "min" | "max") => {
                let a = self.structural_value(scope, &args[0], depth)?;
                let b = self.structural_value(scope, &args[1], depth)?;
                Some(if function.name == "min" { a.min(b) } else { a.max(b) })
            }
            _ => not_fixed(self, e.span),
        }
    }

    /// A structural parameter's value, from its default or modifier.
    fn structural_param(&mut self, p: ParamId, used_at: Span, depth: usize) -> Option<f64> {
        if let Some(&v) = self.structural_values.get(&p) {
            return Some(v);
        }
        let info = &self.params[p.0 as usize];
        if !info.structural {
            let (name, decl) = (info.name.clone(), info.span);
            self.report(
                Diagnostic::error("E0246", format!("`{name}` is not a structural parameter: sizes, indices and loop bounds are fixed at compile time"))
                    .at(used_at, "a run-time parameter")
                    .with_label(decl, "declared here")
                    .with_help("declare it `structural parameter` to size arrays or bound loops with it"),
            );
            return None;
        }
        if depth > MAX_STRUCTURAL_DEPTH {
            return self.fail(
                used_at,
                "E0245",
                "structural parameters refer to each other too deeply (or in a cycle)",
                "here",
            );
        }
        let (expr, scope) = *self.structural_sources.get(&p)?;
        let v = self.structural_value(scope, expr, depth + 1)?;
        self.structural_values.insert(p, v);
        Some(v)
    }

    /// `sum`, `product`, `min` and `max` of one array or generator; `None` for any
    /// other call.
    pub(super) fn reduction(
        &mut self,
        scope: InstId,
        name: &str,
        args: &'a [Expr],
        span: Span,
        ctx: Ctx,
    ) -> Option<Option<(ExprId, Ty)>> {
        let reduction = match (name, args.len()) {
            ("sum", _) => Reduction::Sum,
            ("product", _) => Reduction::Product,
            ("min", 1) => Reduction::Min,
            ("max", 1) => Reduction::Max,
            _ => return None,
        };
        if args.len() != 1 {
            return Some(self.fail(
                span,
                "E0215",
                &format!("`{name}` takes 1 argument, an array, found {}", args.len()),
                "here",
            ));
        }
        let saved = self.element.take();
        let terms = self.terms(scope, name, &args[0], ctx);
        self.element = saved;
        let Some(terms) = terms else { return Some(None) };
        Some(self.combine(reduction, name, terms, span))
    }

    /// The values a reduction combines, each lowered with its type.
    fn terms(&mut self, scope: InstId, name: &str, arg: &'a Expr, ctx: Ctx) -> Option<Vec<(ExprId, Ty, Span)>> {
        let mut terms = Vec::new();
        if let ExprKind::Generator { body, head } = &arg.kind {
            let (from, to) = self.range(scope, head)?;
            for value in from..=to {
                self.bindings.push((&head.var.name, value));
                let term = self.lower(scope, body, ctx);
                self.bindings.pop();
                let (e, ty) = term?;
                terms.push((e, ty, body.span));
            }
            return Some(terms);
        }
        let Ok(Some(n)) = self.shape(scope, arg) else {
            return self.fail(arg.span, "E0241", &format!("`{name}` takes an array"), "not an array");
        };
        for k in 0..n {
            self.element = Some((k, n));
            let (e, ty) = self.lower(scope, arg, ctx)?;
            terms.push((e, ty, arg.span));
        }
        Some(terms)
    }

    /// Combines the terms pairwise, so that a sum of a million terms is an
    /// expression of depth 20, not a million.
    fn combine(
        &mut self,
        reduction: Reduction,
        name: &str,
        terms: Vec<(ExprId, Ty, Span)>,
        span: Span,
    ) -> Option<(ExprId, Ty)> {
        let Some(&(_, first, first_span)) = terms.first() else {
            return match reduction {
                Reduction::Sum => Some((self.pool.constant(0.0), Ty::Num(None))),
                Reduction::Product => Some((self.pool.constant(1.0), Ty::Num(None))),
                _ => self.fail(
                    span,
                    "E0241",
                    &format!("`{name}` of an empty array has no value"),
                    "empty",
                ),
            };
        };
        if first == Ty::Bool {
            return self.fail(first_span, "E0303", &format!("`{name}` takes numbers"), "a condition");
        }
        // A product's dimension is the product of its terms'; the others' is their common one.
        let mut dim = match (reduction, first) {
            (Reduction::Product, _) => None,
            (_, Ty::Num(d)) => d,
            (_, Ty::Bool) => None,
        };
        let mut level: Vec<ExprId> = Vec::with_capacity(terms.len());
        for &(e, ty, at) in &terms {
            let d = match (reduction, ty) {
                (_, Ty::Bool) => return self.fail(at, "E0303", &format!("`{name}` takes numbers"), "a condition"),
                (Reduction::Product, Ty::Num(None)) => dim,
                (Reduction::Product, Ty::Num(Some(d))) => Some(dim.unwrap_or(Dim::NONE).mul(d)),
                _ => match self.unify(Ty::Num(dim), ty, first_span, at, &format!("the terms of `{name}`"))? {
                    Ty::Num(d) => d,
                    Ty::Bool => None,
                },
            };
            dim = d;
            level.push(e);
        }
        while level.len() > 1 {
            let mut next = Vec::with_capacity(level.len().div_ceil(2));
            for pair in level.chunks(2) {
                next.push(match (pair, reduction) {
                    ([a], _) => *a,
                    ([a, b], Reduction::Sum) => self.pool.add(*a, *b),
                    ([a, b], Reduction::Product) => self.pool.mul(*a, *b),
                    ([a, b], Reduction::Min) => self.pool.f2(Func2::Min, *a, *b),
                    ([a, b], _) => self.pool.f2(Func2::Max, *a, *b),
                    _ => unreachable!("chunks of two"),
                });
            }
            level = next;
        }
        Some((level[0], Ty::Num(dim)))
    }
}

/// A number (`0`, `-1 m`): the one single value an array equation may set every
/// element to.
fn is_number(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Number { .. } => true,
        ExprKind::Unary { operand, .. } => is_number(operand),
        _ => false,
    }
}

/// The name an element is declared under.
pub(super) fn element_ident(element: &Element) -> &ehac_dsl::ast::Ident {
    match element {
        Element::Parameter(p) => &p.name,
        Element::Variable(v) => &v.name,
        Element::Node(n) => &n.name,
        Element::Port(p) => &p.name,
        Element::Instance(i) => &i.name,
        Element::Table(t) => &t.name,
        Element::Array(a) => element_ident(&a.element),
    }
}
