//! Modifiers and the second pass: modifiers travel down the instance tree to the
//! element they name, variable attributes (`start`, `fixed`, `nominal`,
//! `stateSelect`) are sorted out, and the values they bind are kept as jobs, run once
//! every name of the tree exists.

use ehac_dsl::ast::{Connect, ConnectFor, Equation, Expr, ExprKind, Modifier};
use ehac_dsl::Diagnostic;

use super::{Ctx, Flattener, InstId, Ty};
use crate::expr::{ParamId, VarId};
use crate::flat::StateSelect;

/// A modifier on its way down the tree: `parts[depth..]` is what is left of its target.
#[derive(Clone, Copy)]
pub(super) struct PendingMod<'a> {
    pub(super) modifier: &'a Modifier,
    pub(super) depth: usize,
    pub(super) scope: InstId,
    /// Written on an array of instances: the element (from 0) and the number of
    /// elements, for which an array in the value stands for its element.
    pub(super) element: Option<(usize, usize)>,
}

impl PendingMod<'_> {
    pub(super) fn head(&self) -> Option<&str> {
        self.modifier.target.parts.get(self.depth).map(|p| p.name.as_str())
    }

    pub(super) fn rest(&self) -> usize {
        self.modifier.target.parts.len() - self.depth
    }
}

pub(super) enum Job<'a> {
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
    /// A value for one element of an array (`x[k]`, `seg[k].R`): `job` lowered
    /// with arrays standing for their element (0-based) of that many.
    InElement {
        element: (usize, usize),
        job: Box<Job<'a>>,
    },
    ConnectFor {
        lp: &'a ConnectFor,
        scope: InstId,
    },
}

impl<'a> Flattener<'a> {
    /// Modifiers aimed at element `name`, outer ones first; marks them used.
    pub(super) fn take_mods(mods: &[PendingMod<'a>], used: &mut [bool], name: &str) -> Vec<PendingMod<'a>> {
        let mut out = Vec::new();
        for (i, m) in mods.iter().enumerate() {
            if m.head() == Some(name) {
                used[i] = true;
                out.push(*m);
            }
        }
        out
    }

    pub(super) fn attribute_error(&mut self, m: &PendingMod<'a>, why: &str) {
        self.report(
            Diagnostic::error("E0203", format!("cannot modify `{}`", m.modifier.target.dotted()))
                .at(m.modifier.target.span, why),
        );
    }

    pub(super) fn attributes(
        &mut self,
        id: InstId,
        var: VarId,
        attrs: &'a [Modifier],
        mods: &[PendingMod<'a>],
        used: &mut [bool],
        name: &str,
    ) {
        type Value<'e> = Option<(&'e Expr, InstId, Option<(usize, usize)>)>;
        let (mut start, mut fixed, mut nominal): (Value<'a>, Value<'a>, Value<'a>) = (None, None, None);
        let local = attrs.iter().map(|m| PendingMod {
            modifier: m,
            depth: 0,
            scope: id,
            element: None,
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
                Some("start") => start = Some((&m.modifier.value, m.scope, self.declaring.or(m.element))),
                Some("fixed") => fixed = Some((&m.modifier.value, m.scope, self.declaring.or(m.element))),
                Some("nominal") => nominal = Some((&m.modifier.value, m.scope, self.declaring.or(m.element))),
                Some("stateSelect") => self.state_select(var, &m.modifier.value),
                _ => self.attribute_error(
                    &m,
                    "a variable's attributes are `start`, `fixed`, `nominal` and `stateSelect`",
                ),
            }
        }
        if let Some((expr, scope, element)) = start {
            self.push_job(Job::Start { var, expr, scope }, element);
        }
        if let Some((expr, scope, element)) = fixed {
            self.push_job(Job::Fixed { var, expr, scope }, element);
        }
        if let Some((expr, scope, element)) = nominal {
            self.push_job(Job::Nominal { var, expr, scope }, element);
        }
    }

    /// Queues a job, for one element of an array when `element` says which.
    pub(super) fn push_job(&mut self, job: Job<'a>, element: Option<(usize, usize)>) {
        match element {
            Some(element) => self.jobs.push(Job::InElement {
                element,
                job: Box::new(job),
            }),
            None => self.jobs.push(job),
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
                    "E0233",
                    "`stateSelect` must be `never`, `avoid`, `default`, `prefer` or `always`",
                )
                .at(value.span, "not a state selection"),
            ),
        }
    }

    pub(super) fn run_jobs(&mut self) {
        let jobs = std::mem::take(&mut self.jobs);
        for job in &jobs {
            self.run_job(job);
        }
    }

    fn run_job(&mut self, job: &Job<'a>) {
        let params_ctx = Ctx {
            params_only: true,
            no_event: true,
        };
        {
            match *job {
                Job::InElement { element, ref job } => {
                    self.element = Some(element);
                    self.run_job(job);
                    self.element = None;
                }
                Job::ParamValue { param, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        return;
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
                        return;
                    };
                    let (dim, span) = (self.vars[var.0 as usize].dim, self.vars[var.0 as usize].span);
                    self.expect_dim(ty, dim, expr.span, span, "start value of");
                    self.vars[var.0 as usize].start = Some(value);
                    self.vars[var.0 as usize].start_span = Some(expr.span);
                }
                Job::Nominal { var, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        return;
                    };
                    let (dim, span) = (self.vars[var.0 as usize].dim, self.vars[var.0 as usize].span);
                    self.expect_dim(ty, dim, expr.span, span, "nominal value of");
                    self.vars[var.0 as usize].nominal = Some(value);
                }
                Job::Fixed { var, expr, scope } => {
                    let Some((value, ty)) = self.lower(scope, expr, params_ctx) else {
                        return;
                    };
                    match (ty, self.pool.as_const(value)) {
                        (Ty::Bool, Some(v)) => self.vars[var.0 as usize].fixed = Some(v != 0.0),
                        _ => self.report(
                            Diagnostic::error("E0234", "`fixed` must be `true` or `false`")
                                .at(expr.span, "not a constant boolean"),
                        ),
                    }
                }
                Job::Equation { eq, scope, initial } => self.equation(eq, scope, initial),
                Job::Connect { connect, scope } => self.connects.push((connect, scope, 0)),
                Job::ConnectFor { lp, scope } => self.connect_loop(lp, scope),
            }
        }
    }
}
