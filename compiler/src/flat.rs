//! The flat model: every variable, parameter and equation of an instantiated model
//! under its full dotted name, with the spans of the source that produced it.
//! Connections are already equations here. This is the stable contract between the
//! front end and the structural stages.

use std::sync::Arc;

use ehac_dsl::units::Dim;
use ehac_dsl::Span;

use crate::expr::{ExprId, ExprPool, ParamId, VarId};

#[derive(Clone, Debug)]
pub struct FlatVar {
    pub name: String,
    pub dim: Dim,
    /// Start value, an expression over parameters, and where it was written.
    pub start: Option<ExprId>,
    pub start_span: Option<Span>,
    /// `fixed` attribute: `Some(true)` forces the start value at initialization.
    pub fixed: Option<bool>,
    /// `stateSelect` attribute: how much the variable wants to be a state.
    pub state_select: StateSelect,
    /// `nominal` attribute, an expression over parameters: the variable's typical
    /// magnitude, which scales its absolute tolerance.
    pub nominal: Option<ExprId>,
    /// Assigned in `when` clauses (or declared `discrete`): constant between events.
    pub discrete: bool,
    /// Made by the compiler (the held value of `floor`, the flag of `initial()`),
    /// not declared: left out of the results unless asked for by name.
    pub hidden: bool,
    pub span: Span,
}

/// Modelica's `stateSelect` attribute, in increasing wish to be a state. Where index
/// reduction must choose which of several differentiated variables stay states,
/// `never` and `always` are kept if at all possible, `avoid` and `prefer` weigh
/// below a start value the user wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum StateSelect {
    Never,
    Avoid,
    #[default]
    Default,
    Prefer,
    Always,
}

impl StateSelect {
    pub const NAMES: [&'static str; 5] = ["never", "avoid", "default", "prefer", "always"];

    /// `never`, ..., `always` (also spelled `StateSelect.never` as in Modelica).
    pub fn from_name(name: &str) -> Option<Self> {
        let name = name.strip_prefix("StateSelect.").unwrap_or(name);
        let all = [Self::Never, Self::Avoid, Self::Default, Self::Prefer, Self::Always];
        Self::NAMES.iter().position(|&n| n == name).map(|i| all[i])
    }

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The choice for a set of aliases: what one of them asks beyond `default`,
    /// the strongest wish when several do.
    pub fn merge(self, other: Self) -> Self {
        match (self, other) {
            (Self::Default, o) | (o, Self::Default) => o,
            (a, b) => a.max(b),
        }
    }
}

#[derive(Clone, Debug)]
pub struct FlatParam {
    pub name: String,
    pub dim: Dim,
    /// Default value: a constant, or an expression over other parameters (derived).
    pub value: ExprId,
    pub structural: bool,
    /// Declared `Boolean`: its value is a condition (1 or 0), usable in `if`.
    pub boolean: bool,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct FlatEquation {
    /// The equation as `residual = 0` (left side minus right side).
    pub residual: ExprId,
    pub span: Span,
    /// Dotted path of the component instance the equation came from (`""` = top),
    /// shared by the equations of one instance.
    pub origin: Arc<str>,
}

/// A node after flattening: its across variables (connections made them equal to
/// others' by equations) and where the model's own text declares the part it
/// belongs to (`motor = DCMotor()` for `motor.r.p`).
#[derive(Clone, Debug)]
pub struct FlatNode {
    pub across: Vec<VarId>,
    pub span: Span,
}

/// Solver settings from the model's `experiment` section, in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    pub start: f64,
    pub stop: f64,
    pub tolerance: f64,
    /// Absolute tolerance; `None` lets the run choose `tolerance * 1e-2`.
    pub atol: Option<f64>,
    /// Output interval; `None` lets the run choose (stop - start) / 500.
    pub interval: Option<f64>,
    /// The integrator by its `--solver` name (`solver = cvode_bdf` reads
    /// `cvode-bdf`, `erk_VERNER_8_5_6` reads `erk:VERNER_8_5_6`), checked by the
    /// run, which knows the solvers; `None` is IDA.
    pub solver: Option<(String, Span)>,
    /// A fixed step for an explicit method.
    pub step: Option<f64>,
}

impl Default for Experiment {
    fn default() -> Self {
        Experiment {
            start: 0.0,
            stop: 1.0,
            tolerance: 1e-6,
            atol: None,
            interval: None,
            solver: None,
            step: None,
        }
    }
}

/// When a `when` branch fires.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trigger {
    /// `sample(start, period)`: at `start + k period`, scheduled exactly.
    Sample { start: ExprId, period: ExprId },
    /// A boolean expression: fires when it becomes true.
    Condition(ExprId),
}

/// One branch of a `when` / `elsewhen` chain.
#[derive(Clone, Debug)]
pub struct WhenBranch {
    pub trigger: Trigger,
    /// `v = expr`: the new value of discrete variable `v`.
    pub assignments: Vec<(VarId, ExprId, Span)>,
    /// `reinit(x, expr)`: a new value for state `x`.
    pub reinits: Vec<(VarId, ExprId, Span)>,
    /// `terminate("message")`: the run ends successfully once this branch fired.
    pub terminate: Option<(String, Span)>,
    pub span: Span,
}

/// `assert(condition, "message")`: a condition the run checks after every step
/// and event, evaluated directly (it generates no events of its own).
#[derive(Clone, Debug)]
pub struct FlatAssert {
    pub condition: ExprId,
    pub message: String,
    pub span: Span,
}

/// A `when` statement: of its branches, only the first that fires acts.
#[derive(Clone, Debug)]
pub struct FlatWhen {
    pub branches: Vec<WhenBranch>,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct FlatModel {
    pub name: String,
    pub pool: ExprPool,
    pub vars: Vec<FlatVar>,
    pub params: Vec<FlatParam>,
    pub equations: Vec<FlatEquation>,
    pub initial_equations: Vec<FlatEquation>,
    pub whens: Vec<FlatWhen>,
    pub asserts: Vec<FlatAssert>,
    /// The hidden discrete variable that is 1 during initialization and at the
    /// initial event, 0 after: what `initial()` reads.
    pub initial_flag: Option<VarId>,
    /// Where each event-generating relation was written, for chattering reports.
    pub relation_spans: Vec<(crate::expr::RelationId, Span)>,
    /// Every node's across variables, for the check that each has a reference.
    pub nodes: Vec<FlatNode>,
    pub experiment: Experiment,
    /// The model's own `input` and `output` declarations: its interface, which
    /// alias and explicit elimination keep as unknowns so that linearization can
    /// differentiate by them and read them.
    pub inputs: Vec<VarId>,
    pub outputs: Vec<VarId>,
}

impl FlatModel {
    pub fn var(&self, v: VarId) -> &FlatVar {
        &self.vars[v.0 as usize]
    }

    pub fn param(&self, p: ParamId) -> &FlatParam {
        &self.params[p.0 as usize]
    }
}
