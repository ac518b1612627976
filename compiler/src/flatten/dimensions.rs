//! Dimensions: the dimension of a declared type, and expressions lowered into the
//! pool with their dimension inferred and checked at every operator and built-in
//! function, so that a unit mismatch is reported where it is written.

use ehac_dsl::ast::{BinaryOp, Expr, ExprKind, TypeRef, UnaryOp};
use ehac_dsl::units::{self, Dim};
use ehac_dsl::{Diagnostic, Span};

use super::{Ctx, Flattener, InstId, Member, Ty};
use crate::expr::{CmpOp, ExprId, Func1, Func2, Node};

impl<'a> Flattener<'a> {
    pub(super) fn type_dim(&mut self, ty: Option<&TypeRef>) -> Dim {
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

    /// Checks that a value of type `ty` fits a declaration of dimension `dim`.
    pub(super) fn expect_dim(&mut self, ty: Ty, dim: Dim, value_span: Span, decl_span: Span, what: &str) {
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

    pub(super) fn lower(&mut self, scope: InstId, e: &'a Expr, ctx: Ctx) -> Option<(ExprId, Ty)> {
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
            ExprKind::Array(items) => match self.element {
                Some((k, n)) if items.len() == n => self.lower(scope, &items[k], ctx),
                Some((_, n)) => self.fail(
                    e.span,
                    "E0242",
                    &format!("this array has {} values, for {n} elements", items.len()),
                    &format!("{} values", items.len()),
                ),
                None => self.fail(e.span, "E0241", "an array of values is not a value", "an array"),
            },
            ExprKind::Generator { .. } => self.fail(
                e.span,
                "E0241",
                "a generator is the argument of `sum`, `product`, `min` or `max`",
                "a generator",
            ),
        }
    }

    /// The common dimension of two operands that must agree (sum, comparison, `if`).
    pub(super) fn unify(&mut self, a: Ty, b: Ty, a_span: Span, b_span: Span, what: &str) -> Option<Ty> {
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
        lhs: &'a Expr,
        rhs: &'a Expr,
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
        args: &'a [Expr],
        span: Span,
        ctx: Ctx,
    ) -> Option<(ExprId, Ty)> {
        if let Some(reduced) = self.reduction(scope, name, args, span, ctx) {
            return reduced;
        }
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
        let in_function = !self.frames.is_empty();
        if in_function && matches!(name, "der" | "pre" | "initial" | "sample") {
            return self.refuse_in_function(name, name_span);
        }
        if let (false, Some(Member::Broken)) = (in_function, self.inst(scope).members.get(name)) {
            return None;
        }
        if let (false, Some(Member::Table(f))) = (in_function, self.inst(scope).members.get(name)) {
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
            let (v, ty) = self.lower(scope, &args[0], ctx)?;
            let dim = match ty {
                Ty::Num(d) => d
                    .unwrap_or(Dim::NONE)
                    .div(units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE)),
                Ty::Bool => return self.fail(args[0].span, "E0303", "`der` of a condition", "boolean"),
            };
            if let Node::Var(var) = self.pool.node(v) {
                return Some((self.pool.der(var), Ty::Num(Some(dim))));
            }
            if let ExprKind::Path(_) = &args[0].kind {
                return self.fail(
                    args[0].span,
                    "E0216",
                    "`der` takes a variable or an expression of variables",
                    "a parameter or constant",
                );
            }
            let Some(d) = self.der_of(v) else {
                return self.fail(
                    args[0].span,
                    "E0216",
                    "`der` of an expression that reads a derivative",
                    "already reads `der`",
                );
            };
            return Some((d, Ty::Num(Some(dim))));
        }
        if name == "initial" {
            arity(0, self)?;
            if ctx.params_only {
                return self.fail(span, "E0207", "a parameter cannot depend on `initial()`", "here");
            }
            return Some((self.initial_flag(span), Ty::Bool));
        }
        if matches!(name, "floor" | "ceil" | "integer" | "sign") {
            arity(1, self)?;
            let (a, ty) = self.lower(scope, &args[0], ctx)?;
            let direct = ctx.no_event || ctx.params_only;
            return match ty {
                Ty::Num(_) if name == "sign" => Some((self.sign(a, direct, span), Ty::Num(Some(Dim::NONE)))),
                Ty::Num(Some(d)) if !d.is_none() => self.fail(
                    args[0].span,
                    "E0301",
                    &format!("`{name}` needs a dimensionless argument, this is in {d}"),
                    "its integer part depends on the unit: divide by one",
                ),
                Ty::Num(_) => Some((
                    self.integer_function(name, &[a], direct, span),
                    Ty::Num(Some(Dim::NONE)),
                )),
                Ty::Bool => self.fail(
                    args[0].span,
                    "E0303",
                    &format!("`{name}` takes a number"),
                    "a condition",
                ),
            };
        }
        if matches!(name, "div" | "mod" | "rem") {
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
            if ty == Ty::Bool {
                return self.fail(span, "E0303", &format!("`{name}` takes numbers"), "conditions here");
            }
            let direct = ctx.no_event || ctx.params_only;
            let out = if name == "div" { Ty::Num(Some(Dim::NONE)) } else { ty };
            return Some((self.integer_function(name, &[a, b], direct, span), out));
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
        if let Some(decl) = self.library.function(name) {
            let mut outputs = self.call_function(scope, decl, args, span, ctx)?;
            if outputs.is_empty() {
                let message = format!("`{name}` has no output to use in an expression");
                return self.fail(span, "E0225", &message, "this call");
            }
            return Some(outputs.swap_remove(0));
        }
        let similar = self.library.similar_functions(name);
        let mut d = Diagnostic::error("E0217", format!("unknown function `{name}`"))
            .at(name_span, "not a built-in or user function");
        if !similar.is_empty() {
            d = d.with_help(format!(
                "did you mean {}?",
                similar.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
            ));
        }
        self.report(d);
        None
    }
}
