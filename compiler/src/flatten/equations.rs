//! Equations: plain equations become residuals with their units checked, `when`
//! statements become triggers with assignments and `reinit`s, and the experiment
//! section becomes the run settings.

use ehac_dsl::ast::{ComponentDecl, Equation, EquationKind, Expr, ExprKind, Path};
use ehac_dsl::units::{self, Dim};
use ehac_dsl::{Diagnostic, Span};

use super::{Ctx, Flattener, InstId, Ty};
use crate::expr::{Node, VarId};
use crate::flat::{Experiment, FlatAssert, FlatEquation, FlatWhen, Trigger, WhenBranch};

impl<'a> Flattener<'a> {
    pub(super) fn equation(&mut self, eq: &'a Equation, scope: InstId, initial: bool) {
        let ctx = Ctx {
            params_only: false,
            no_event: initial,
        };
        match &eq.kind {
            EquationKind::Simple { lhs, rhs } => {
                if self.element.is_none() {
                    match self.equation_shape(eq, scope, lhs, rhs) {
                        Err(()) => return,
                        Ok(Some(n)) => return self.array_equation(eq, scope, initial, n),
                        Ok(None) => {}
                    }
                }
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
                self.push_equation(residual, eq.span, scope, initial);
            }
            EquationKind::Tuple { targets, call } => self.tuple(scope, targets, call, eq.span, (initial, ctx)),
            EquationKind::When { branches } if !initial => self.when(eq, branches, scope),
            EquationKind::When { .. } => self.report(
                Diagnostic::error("E0214", "`when` cannot appear in initial equations")
                    .at(eq.span, "move it to `equations`"),
            ),
            EquationKind::Reinit { .. } => self.report(
                Diagnostic::error("E0214", "`reinit` is only allowed inside `when`").at(eq.span, "outside a `when`"),
            ),
            EquationKind::For { head, equations } => self.for_equations(head, equations, scope, initial),
            EquationKind::Terminate { .. } => self.report(
                Diagnostic::error("E0214", "`terminate` is only allowed inside `when`").at(eq.span, "outside a `when`"),
            ),
            EquationKind::Assert { condition, message } => self.assert(scope, condition, message, eq.span),
        }
    }

    fn push_equation(&mut self, residual: crate::expr::ExprId, span: Span, scope: InstId, initial: bool) {
        let origin = self.inst(scope).origin.clone();
        let flat = FlatEquation { residual, span, origin };
        if initial {
            self.initial_equations.push(flat);
        } else {
            self.equations.push(flat);
            self.inst_mut(scope).equations += 1;
        }
    }

    /// `(a, b) = f(x)`: one equation per target, with the function's outputs
    /// in order.
    fn tuple(&mut self, scope: InstId, targets: &'a [Path], call: &'a Expr, span: Span, (initial, ctx): (bool, Ctx)) {
        let ExprKind::Call { function, args } = &call.kind else {
            return;
        };
        let Some(decl) = self.library.function(&function.name) else {
            self.report(
                Diagnostic::error("E0217", format!("unknown function `{}`", function.name))
                    .at(function.span, "not a user function")
                    .with_help("several outputs come from a `function` with several `output`s"),
            );
            return;
        };
        let Some(outputs) = self.call_function(scope, decl, args, call.span, ctx) else {
            return;
        };
        if targets.len() > outputs.len() {
            let message = format!(
                "`{}` has {} output{}, the equation names {}",
                function.name,
                outputs.len(),
                if outputs.len() == 1 { "" } else { "s" },
                targets.len()
            );
            self.report(Diagnostic::error("E0215", message).at(span, "too many names on the left"));
            return;
        }
        for (target, (value, ty)) in targets.iter().zip(outputs) {
            let Some((t, tt)) = self.lower_path(scope, target, ctx) else {
                continue;
            };
            if self
                .unify(tt, ty, target.span, call.span, "a variable and the output it is given")
                .is_some()
            {
                let residual = self.pool.sub(t, value);
                self.push_equation(residual, span, scope, initial);
            }
        }
    }

    /// `assert(condition, "message")`: checked directly after every step and
    /// event, so its comparisons generate no events.
    fn assert(&mut self, scope: InstId, condition: &'a Expr, message: &str, span: Span) {
        let ctx = Ctx {
            params_only: false,
            no_event: true,
        };
        let Some((c, ty)) = self.lower(scope, condition, ctx) else {
            return;
        };
        if ty != Ty::Bool {
            self.report(
                Diagnostic::error("E0303", "an `assert` needs a condition")
                    .at(condition.span, "a number here")
                    .with_help("write a comparison, e.g. `assert(p > 0 Pa, \"pressure must stay positive\")`"),
            );
            return;
        }
        self.asserts.push(FlatAssert {
            condition: c,
            message: message.to_string(),
            span,
        });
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
                terminate: None,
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
                    EquationKind::For { .. } => self.report(
                        Diagnostic::error("E0214", "a `for` loop cannot be inside a `when`")
                            .at(inner.span, "inside a `when`")
                            .with_help("put the `when` inside the loop: one `when` per value"),
                    ),
                    EquationKind::Terminate { message } => out.terminate = Some((message.clone(), inner.span)),
                    EquationKind::Tuple { .. } => self.report(
                        Diagnostic::error("E0214", "an equation of several outputs cannot be inside `when`")
                            .at(inner.span, "inside a `when`"),
                    ),
                    EquationKind::Assert { .. } => self.report(
                        Diagnostic::error("E0214", "`assert` belongs in `equations`, not inside `when`")
                            .at(inner.span, "inside a `when`"),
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

    pub(super) fn experiment(&mut self, decl: &'a ComponentDecl, top: InstId) -> Experiment {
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
}
