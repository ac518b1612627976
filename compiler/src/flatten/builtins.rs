//! Built-ins that need more than one node: `initial()`, the integer functions
//! (`floor`, `ceil`, `integer`, `div`, `mod`, `rem`), whose values jump and so are
//! held between events, `sign` with events, and `der` of an expression.
//!
//! A jumping function of a continuous expression `u` reads a hidden discrete
//! variable `n`, set by a hidden `when` that fires wherever `u` leaves
//! `[pre(n), pre(n) + 1)` (two relations, so IDA locates the crossing; `n` moves
//! at least one integer the way `u` left) and at the initial event; during
//! initialization, before any event, the function is evaluated directly. Inside
//! `noEvent`, parameter expressions, initial equations and `when` bodies
//! (evaluated once, at an event) it is direct too.

use ehac_dsl::units::Dim;
use ehac_dsl::Span;

use super::Flattener;
use crate::expr::{CmpOp, ExprId, Func1, Func2, Node, VarId};
use crate::flat::{FlatVar, FlatWhen, StateSelect, Trigger, WhenBranch};

impl Flattener<'_> {
    /// A hidden discrete variable (no component declares it, so it counts as
    /// assigned by its hidden `when`).
    fn hidden_var(&mut self, name: String, start: Option<ExprId>, span: Span) -> VarId {
        let v = VarId(self.vars.len() as u32);
        self.vars.push(FlatVar {
            name,
            dim: Dim::NONE,
            start,
            start_span: None,
            fixed: None,
            state_select: StateSelect::Default,
            nominal: None,
            discrete: true,
            hidden: true,
            span,
        });
        self.when_assigned.resize(self.vars.len(), false);
        self.when_assigned[v.0 as usize] = true;
        v
    }

    /// `initial()`: the flag variable, 1 from the start until the initial event
    /// clears it (the `when` that does is added last, by [`Flattener::finish_initial`]).
    pub(super) fn initial_flag(&mut self, span: Span) -> ExprId {
        let flag = match self.initial_flag {
            Some(v) => v,
            None => {
                let one = self.pool.constant(1.0);
                let v = self.hidden_var("initial()".to_string(), Some(one), span);
                self.initial_flag = Some(v);
                v
            }
        };
        self.pool.var(flag)
    }

    /// The `when initial() then initial() := 0` that ends the initial phase, after
    /// every other `when`, so the branches that fire at the initial event read
    /// the flag still set.
    pub(super) fn finish_initial(&mut self) {
        let Some(flag) = self.initial_flag else { return };
        let span = self.vars[flag.0 as usize].span;
        let condition = self.pool.var(flag);
        let zero = self.pool.constant(0.0);
        self.whens.push(FlatWhen {
            branches: vec![WhenBranch {
                trigger: Trigger::Condition(condition),
                assignments: vec![(flag, zero, span)],
                reinits: Vec::new(),
                terminate: None,
                span,
            }],
            span,
        });
    }

    /// `floor(u)`, evaluated directly where no events are wanted, else held
    /// between the events at which `u` crosses an integer.
    pub(super) fn floor(&mut self, u: ExprId, direct: bool, span: Span) -> ExprId {
        let now = self.pool.f1(Func1::Floor, u);
        if direct || self.pool.as_const(u).is_some() || self.params_only_expr(u) {
            return now;
        }
        if let Some(&held) = self.held.get(&u) {
            return held;
        }
        let n = self.hidden_var(format!("floor#{}", self.held.len() + 1), None, span);
        let pre = self.pool.pre(n);
        let one = self.pool.constant(1.0);
        let upper = self.pool.add(pre, one);
        let below = self.pool.relation_node(CmpOp::Lt, u, pre);
        let above = self.pool.relation_node(CmpOp::Ge, u, upper);
        for rel in [below, above] {
            if let Node::Relation(r) = self.pool.node(rel) {
                self.relation_spans.push((r, span));
            }
        }
        let flag = self.initial_flag(span);
        // Leaving the interval, `n` moves at least one integer the way `u` left
        // it: at a crossing located exactly on an integer `floor(u)` is still the
        // old value, and the relation (on the side the solution moves into) says
        // where the solution goes.
        let down = self.pool.sub(pre, one);
        let down = self.pool.f2(Func2::Min, now, down);
        let up = self.pool.f2(Func2::Max, now, upper);
        // A branch per way out, each firing where its relation becomes true, so
        // that leaving downwards right after leaving upwards (a `u` that starts
        // on an integer and falls) fires again; then the initial event.
        let branch = |trigger, value| WhenBranch {
            trigger: Trigger::Condition(trigger),
            assignments: vec![(n, value, span)],
            reinits: Vec::new(),
            terminate: None,
            span,
        };
        self.whens.push(FlatWhen {
            branches: vec![branch(below, down), branch(above, up), branch(flag, now)],
            span,
        });
        let value = self.pool.var(n);
        let held = self.pool.select(flag, now, value);
        self.held.insert(u, held);
        held
    }

    /// `true` if `e` reads no variable, derivative or time: a parameter
    /// expression, constant during a run, needs no events.
    fn params_only_expr(&self, e: ExprId) -> bool {
        let mut only = true;
        self.pool.postorder(&[e], |id| {
            if matches!(
                self.pool.node(id),
                Node::Var(_) | Node::Der(_) | Node::Pre(_) | Node::Time | Node::Relation(_)
            ) {
                only = false;
            }
        });
        only
    }

    /// The integer functions of Modelica, over [`Flattener::floor`]: `ceil(x) =
    /// -floor(-x)`; `integer` is `floor`; `div(x, y)` truncates `x / y` toward
    /// zero, `sign(x / y) floor(|x / y|)`; `mod(x, y) = x - floor(x / y) y`;
    /// `rem(x, y) = x - div(x, y) y`. The sign in `div` is taken without an
    /// event: where `x / y` changes sign, `floor(|x / y|)` is 0.
    pub(super) fn integer_function(&mut self, name: &str, args: &[ExprId], direct: bool, span: Span) -> ExprId {
        match (name, args) {
            ("floor" | "integer", &[x]) => self.floor(x, direct, span),
            ("ceil", &[x]) => {
                let minus = self.pool.neg(x);
                let f = self.floor(minus, direct, span);
                self.pool.neg(f)
            }
            ("mod", &[x, y]) => {
                let q = self.pool.div(x, y);
                let f = self.floor(q, direct, span);
                let fy = self.pool.mul(f, y);
                self.pool.sub(x, fy)
            }
            ("div", &[x, y]) => self.truncated(x, y, direct, span),
            (_, &[x, y]) => {
                let d = self.truncated(x, y, direct, span);
                let dy = self.pool.mul(d, y);
                self.pool.sub(x, dy)
            }
            _ => self.pool.constant(f64::NAN),
        }
    }

    fn truncated(&mut self, x: ExprId, y: ExprId, direct: bool, span: Span) -> ExprId {
        let q = self.pool.div(x, y);
        let magnitude = self.pool.f1(Func1::Abs, q);
        let f = self.floor(magnitude, direct, span);
        let zero = self.pool.constant(0.0);
        let negative = self.pool.cmp(CmpOp::Lt, q, zero);
        let minus = self.pool.neg(f);
        self.pool.select(negative, minus, f)
    }

    /// `sign(x)` with events at the zero crossings of `x` (relations `x > 0` and
    /// `x < 0`), or direct inside `noEvent`.
    pub(super) fn sign(&mut self, x: ExprId, direct: bool, span: Span) -> ExprId {
        if direct || self.params_only_expr(x) {
            return self.pool.f1(Func1::Sign, x);
        }
        let zero = self.pool.constant(0.0);
        let (one, minus_one) = (self.pool.constant(1.0), self.pool.constant(-1.0));
        let positive = self.pool.relation_node(CmpOp::Gt, x, zero);
        let negative = self.pool.relation_node(CmpOp::Lt, x, zero);
        for rel in [positive, negative] {
            if let Node::Relation(r) = self.pool.node(rel) {
                self.relation_spans.push((r, span));
            }
        }
        let otherwise = self.pool.select(negative, minus_one, zero);
        self.pool.select(positive, one, otherwise)
    }

    /// `der(e)` of an expression: its total time derivative, `der` of each
    /// variable it reads times the partial derivative, plus the partial by
    /// `time`. `None` where `e` reads a derivative already (a second derivative
    /// is written `der(v)` of a variable `v = der(x)`).
    /// Discrete variables are constant between events: their derivative is 0.
    pub(super) fn der_of(&mut self, e: ExprId) -> Option<ExprId> {
        let mut nested = false;
        self.pool
            .postorder(&[e], |id| nested |= matches!(self.pool.node(id), Node::Der(_)));
        if nested {
            return None;
        }
        let vars = &self.vars;
        Some(self.pool.time_derivative(e, &mut |pool, v| {
            if vars[v.0 as usize].discrete {
                pool.constant(0.0)
            } else {
                pool.der(v)
            }
        }))
    }
}
