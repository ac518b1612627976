//! Lowering the index-1 DAE to a [`CompiledModel`]: residual, sparse Jacobian,
//! zero-crossing and output tapes over parameter slots, the parameter table with its
//! derived expressions, start values, and the initial-equation system.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::units::Dim;
use ehac_dsl::{Diagnostic, Diagnostics, Span};

use crate::alias::Alias;
use crate::expr::{CmpOp, DenseMemo, ExprId, ExprPool, Node, ParamId, RelationId, VarId};
use crate::flat::{Experiment, StateSelect};
use crate::structure::{Slot, Structured};
use crate::tape::{Hoisted, Inputs, Leaves, Op, Tape, TapeBuilder};

#[derive(Clone, Debug)]
pub struct ParamInfo {
    pub name: String,
    pub dim: Dim,
    pub structural: bool,
    /// Declared `Boolean`: set from text as `true` or `false` (or 1 and 0).
    pub boolean: bool,
    /// The default: a constant or an expression over other parameters.
    pub default: ExprId,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct OutputInfo {
    pub name: String,
    pub dim: Dim,
    /// Where the variable is declared.
    pub span: Span,
    /// Made by the compiler: recorded only when asked for by its exact name.
    pub hidden: bool,
}

/// An event-generating relation of the model.
#[derive(Clone, Debug)]
pub struct RelationInfo {
    pub op: CmpOp,
    /// Index into the root tape's outputs (`lhs - rhs`), for state events.
    pub root: Option<usize>,
    /// For a relation between `time` and parameters: the event time as an expression
    /// of parameters, and whether `lhs - rhs` grows with time.
    pub time_event: Option<(ExprId, bool)>,
}

/// One nonzero of the iteration matrix `dF/dy + cj * dF/dy'`. Its value is the
/// Jacobian tape's output of the same index; `dy` and `dyp` are the tape registers
/// of its two parts (`None`: zero), which initialization reads on their own.
#[derive(Clone, Copy, Debug)]
pub struct JacEntry {
    pub row: u32,
    pub col: u32,
    pub dy: Option<u32>,
    pub dyp: Option<u32>,
}

/// What `ehac check` reports about the structural stages.
#[derive(Clone, Debug, Default)]
pub struct StructureReport {
    pub flat_equations: usize,
    pub flat_variables: usize,
    pub aliases_removed: usize,
    pub states: Vec<String>,
    pub algebraic: Vec<String>,
    /// Equations differentiated by index reduction: span, origin and how often.
    pub differentiated: Vec<(Span, String, u32)>,
    pub dummy_derivatives: Vec<String>,
    pub blocks: usize,
    pub largest_block: usize,
    /// The residuals IDA solves, `0 = ...`, in BLT order.
    pub equations: Vec<String>,
}

/// A model compiled once and simulated any number of times with new parameters.
#[derive(Clone, Debug)]
pub struct CompiledModel {
    pub name: String,
    pub experiment: Experiment,
    pub pool: ExprPool,
    pub params: Vec<ParamInfo>,
    /// Parameters in an order where every derived one comes after its inputs.
    pub param_order: Vec<ParamId>,
    pub column_names: Vec<String>,
    pub differential: Vec<bool>,
    /// Start value expression (over parameters) and `fixed` attribute per column.
    pub start: Vec<(Option<ExprId>, Option<bool>)>,
    /// `nominal` magnitude expression (over parameters) per column, if given.
    pub nominal: Vec<Option<ExprId>>,
    /// Parameter-only subexpressions of the residual, Jacobian and root tapes, over
    /// the parameters: see [`CompiledModel::tape_parameters`].
    pub derived: Tape,
    pub residual: Tape,
    pub row_spans: Vec<Span>,
    /// The iteration matrix: one output per nonzero, reading IDA's `cj`.
    pub jacobian: Tape,
    /// Nonzeros in column-compressed order.
    pub jac_entries: Vec<JacEntry>,
    pub col_start: Vec<usize>,
    pub row_index: Vec<usize>,
    pub relations: Vec<RelationInfo>,
    pub roots: Tape,
    pub outputs: Vec<OutputInfo>,
    pub output_tape: Tape,
    /// Residuals of the initial equations and their (dense-triplet) Jacobian.
    pub initial: Tape,
    pub initial_jac_tape: Tape,
    pub initial_jac: Vec<JacEntry>,
    pub initial_spans: Vec<Span>,
    /// Discrete variables: name and start value expression.
    pub discrete: Vec<(String, Option<ExprId>)>,
    pub clocks: Vec<Clock>,
    /// Trigger conditions of `when` branches, one tape output each.
    pub conditions: Tape,
    pub whens: Vec<Vec<Branch>>,
    /// The `assert` conditions, one output each (1 holds, 0 fails).
    pub asserts: Tape,
    pub assert_info: Vec<AssertInfo>,
    /// The discrete slot `initial()` reads: 1 until the initial event clears it.
    pub initial_flag: Option<u32>,
    /// Where each relation was written (by relation index).
    pub relation_spans: Vec<Option<Span>>,
    pub report: StructureReport,
    /// Things worth knowing that do not stop the model (ignored start values).
    pub warnings: Diagnostics,
    /// The model's own inputs and outputs, which stay unknowns (see [`Interface`]).
    pub interface: Interface,
}

/// The names of the variables a model declares `input` and `output` itself, in
/// declaration order. Each continuous one is a column of its own: elimination
/// leaves it, so its equations stay rows that linearization differentiates.
#[derive(Clone, Debug, Default)]
pub struct Interface {
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
}

/// A `sample(start, period)` clock: ticks at `start + k period`.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    pub start: ExprId,
    pub period: ExprId,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BranchTrigger {
    Clock(usize),
    /// Output index in [`CompiledModel::conditions`].
    Condition(usize),
}

/// One `when`/`elsewhen` branch: when it fires, its tape computes the new values of
/// its discrete variables (outputs first) and its `reinit` values (outputs after).
#[derive(Clone, Debug)]
pub struct Branch {
    pub trigger: BranchTrigger,
    pub tape: Tape,
    /// Discrete slot assigned by each of the first outputs.
    pub assigns: Vec<u32>,
    /// Column and sign of each `reinit` target, for the remaining outputs.
    pub reinits: Vec<(u32, f64)>,
    /// `terminate("message")`: the run ends once this branch fired.
    pub terminate: Option<(String, Span)>,
    pub span: Span,
}

/// An `assert`: its condition is an output of [`CompiledModel::asserts`].
#[derive(Clone, Debug)]
pub struct AssertInfo {
    pub message: String,
    pub span: Span,
}

impl CompiledModel {
    pub fn size(&self) -> usize {
        self.column_names.len()
    }

    /// The parameter slots the tapes read: the parameter values `p`, then the
    /// parameter-only subexpressions lifted out of the residual, Jacobian and root
    /// tapes, computed from `p`.
    pub fn tape_parameters(&self, p: &[f64]) -> Vec<f64> {
        let inp = Inputs {
            t: 0.0,
            y: &[],
            yp: &[],
            p,
            relations: &[],
            d: &[],
            pre: &[],
            cj: 0.0,
        };
        let mut out = p.to_vec();
        out.resize(p.len() + self.derived.outputs.len(), 0.0);
        self.derived
            .eval(&inp, &mut self.derived.scratch(), &mut out[p.len()..]);
        out
    }

    pub fn param_index(&self, name: &str) -> Option<ParamId> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .map(|i| ParamId(i as u32))
    }
}

/// Resolves arena leaves to tape inputs after structural analysis.
struct Slots<'a> {
    slot: &'a [Option<Slot>],
    differential: &'a [bool],
    derivative: Vec<Option<VarId>>,
    relation: &'a HashMap<RelationId, u32>,
}

impl Slots<'_> {
    /// Column and whether the leaf is that column's `y'`.
    fn place(&self, v: VarId, is_der: bool) -> Option<(u32, bool)> {
        let slot = self.slot.get(v.0 as usize).copied().flatten();
        if !is_der {
            return match slot {
                Some(Slot::Y(k)) => Some((k, false)),
                Some(Slot::Yp(k)) => Some((k, true)),
                Some(Slot::D(_)) | None => None,
            };
        }
        match slot {
            // `der(x)` of a state is IDA's y'; of anything else, its derivative variable.
            Some(Slot::Y(k)) if self.differential[k as usize] => Some((k, true)),
            _ => self.derivative[v.0 as usize].and_then(|d| self.place(d, false)),
        }
    }
}

impl Leaves for Slots<'_> {
    fn leaf(&self, node: Node) -> Op {
        let placed = |v, d| match self.place(v, d) {
            Some((k, false)) => Op::Y(k),
            Some((k, true)) => Op::Yp(k),
            None => Op::Const(f64::NAN),
        };
        let discrete = |v: VarId| match self.slot.get(v.0 as usize).copied().flatten() {
            Some(Slot::D(k)) => Some(k),
            _ => None,
        };
        match node {
            Node::Var(v) | Node::Pre(v) if discrete(v).is_some() => {
                let k = discrete(v).unwrap_or_default();
                if matches!(node, Node::Pre(_)) {
                    Op::Pre(k)
                } else {
                    Op::D(k)
                }
            }
            Node::Var(v) | Node::Pre(v) => placed(v, false),
            Node::Der(v) => placed(v, true),
            Node::Param(p) => Op::P(p.0),
            Node::Time => Op::Time,
            Node::Relation(r) => Op::Rel(self.relation.get(&r).copied().unwrap_or(0)),
            _ => Op::Const(f64::NAN),
        }
    }
}

/// Nonzero cells of `dF/dy` and `dF/dy'` of `residuals`, in column-major order.
type Parts = Vec<(u32, u32, Option<ExprId>, Option<ExprId>)>;

fn jacobian_parts(pool: &mut ExprPool, residuals: &[ExprId], slots: &Slots) -> Parts {
    let mut parts = Parts::new();
    for (row, &residual) in residuals.iter().enumerate() {
        // One memo for the derivatives of one residual: clearing it costs what
        // the residual is, where one for all would cost what the largest is.
        let mut memo = HashMap::default();
        let order = pool.postorder_list(residual);
        let mut cells: Vec<(u32, Option<ExprId>, Option<ExprId>)> = Vec::new();
        for (v, is_der) in pool.variables(residual) {
            let Some((col, through_yp)) = slots.place(v, is_der) else {
                continue;
            };
            let leaf = if is_der { Node::Der(v) } else { Node::Var(v) };
            let d = pool.diff_in_order(&order, leaf, &mut memo);
            if pool.as_const(d) == Some(0.0) {
                continue;
            }
            let idx = match cells.iter().position(|c| c.0 == col) {
                Some(i) => i,
                None => {
                    cells.push((col, None, None));
                    cells.len() - 1
                }
            };
            let target = if through_yp {
                &mut cells[idx].2
            } else {
                &mut cells[idx].1
            };
            *target = Some(match *target {
                Some(prev) => pool.add(prev, d),
                None => d,
            });
        }
        parts.extend(cells.into_iter().map(|(c, dy, dyp)| (row as u32, c, dy, dyp)));
    }
    parts.sort_unstable_by_key(|&(r, c, _, _)| (c, r));
    parts
}

fn jacobian_tape(
    pool: &ExprPool,
    leaves: &Slots,
    parts: &Parts,
    hoisted: Option<&mut Hoisted>,
) -> (Tape, Vec<JacEntry>) {
    let mut b = match hoisted {
        Some(h) => TapeBuilder::hoisting(pool, leaves, h),
        None => TapeBuilder::new(pool, leaves),
    };
    let entries = parts
        .iter()
        .map(|&(row, col, dy, dyp)| {
            let dy = dy.map(|d| b.register(d));
            let dyp = dyp.map(|d| b.register(d));
            b.output_matrix_entry(dy, dyp);
            JacEntry { row, col, dy, dyp }
        })
        .collect();
    (b.finish(), entries)
}

pub fn lower(mut s: Structured) -> Result<CompiledModel, Diagnostics> {
    fixed_algebraic(&s).into_result(())?;
    let param_order = param_order(&s)?;
    substitute_solved_everywhere(&mut s);
    let n = s.columns.len();
    // Every flat variable is an output, computed from what IDA keeps.
    let output_roots: Vec<ExprId> = {
        let pool = &mut s.simplified.flat.pool;
        let mut memo = DenseMemo::new(pool);
        let alias = &s.simplified.alias;
        let solved = &s.solved;
        (0..alias.len())
            .map(|v| {
                let e = match alias[v] {
                    Alias::Keep => pool.var(VarId(v as u32)),
                    Alias::Of { sign, rep } => {
                        let r = pool.var(rep);
                        if sign < 0.0 {
                            pool.neg(r)
                        } else {
                            r
                        }
                    }
                    Alias::Value(e) => e,
                };
                crate::structure::substitute_solved(pool, solved, &mut memo, e)
            })
            .collect()
    };
    let relation_list = reachable_relations(&s, &output_roots);
    let relation_ids: HashMap<RelationId, u32> =
        relation_list.iter().enumerate().map(|(i, &r)| (r, i as u32)).collect();
    let derivative: Vec<Option<VarId>> = s.vars.iter().map(|v| v.derivative).collect();
    let residuals: Vec<ExprId> = s.rows.iter().map(|&r| s.equations[r].residual).collect();
    let row_spans: Vec<Span> = s.rows.iter().map(|&r| s.equations[r].span).collect();
    let initial_residuals: Vec<ExprId> = s.simplified.flat.initial_equations.iter().map(|e| e.residual).collect();
    let initial_spans: Vec<Span> = s.simplified.flat.initial_equations.iter().map(|e| e.span).collect();

    // Everything that creates arena nodes happens before the tapes borrow the arena.
    let (parts, initial_parts, relation_roots, branches) = {
        let slots = Slots {
            slot: &s.slot,
            differential: &s.differential,
            derivative: derivative.clone(),
            relation: &relation_ids,
        };
        let pool = &mut s.simplified.flat.pool;
        let parts = jacobian_parts(pool, &residuals, &slots);
        let initial_parts = jacobian_parts(pool, &initial_residuals, &slots);
        let relation_roots: Vec<(CmpOp, Option<(ExprId, bool)>, ExprId)> = relation_list
            .iter()
            .map(|&r| {
                let rel = pool.relation(r);
                (rel.op, time_event(pool, rel.lhs, rel.rhs), pool.sub(rel.lhs, rel.rhs))
            })
            .collect();
        let branches = when_branches(pool, &s.simplified.flat.whens, &s.simplified.alias)?;
        (parts, initial_parts, relation_roots, branches)
    };

    let pool = s.pool();
    let leaves = Slots {
        slot: &s.slot,
        differential: &s.differential,
        derivative,
        relation: &relation_ids,
    };

    // The tapes of the outputs and of initialization read the pool as the others
    // do and nothing else of theirs: the second core builds them meanwhile (for
    // a large model, the output tape alone has a root per flat variable).
    let mut compiled = std::thread::scope(|scope| -> Result<CompiledModel, Diagnostics> {
        let side = scope.spawn(|| {
            let mut b = TapeBuilder::new(pool, &leaves);
            for &r in &output_roots {
                b.output(r);
            }
            let output_tape = b.finish();
            let mut b = TapeBuilder::new(pool, &leaves);
            for &r in &initial_residuals {
                b.output(r);
            }
            let initial = b.finish();
            let (initial_jac_tape, initial_jac) = jacobian_tape(pool, &leaves, &initial_parts, None);
            (output_tape, initial, initial_jac_tape, initial_jac)
        });

        // The tapes IDA runs at every step read parameter-only subexpressions from
        // slots filled once per run.
        let mut hoisted = Hoisted::new(s.simplified.flat.params.len() as u32);
        let mut b = TapeBuilder::hoisting(pool, &leaves, &mut hoisted);
        for &r in &residuals {
            b.output(r);
        }
        let residual = b.finish();

        let (jacobian, jac_entries) = jacobian_tape(pool, &leaves, &parts, Some(&mut hoisted));
        let mut col_start = vec![0usize; n + 1];
        for e in &jac_entries {
            col_start[e.col as usize + 1] += 1;
        }
        for c in 0..n {
            col_start[c + 1] += col_start[c];
        }
        let row_index = jac_entries.iter().map(|e| e.row as usize).collect();

        let mut b = TapeBuilder::hoisting(pool, &leaves, &mut hoisted);
        let relations = relation_roots
            .iter()
            .map(|&(op, time_event, g)| RelationInfo {
                op,
                time_event,
                root: time_event.is_none().then(|| b.output(g)),
            })
            .collect();
        let roots = b.finish();
        let mut b = TapeBuilder::new(pool, &leaves);
        for &r in &hoisted.roots {
            b.output_lifted(r);
        }
        let derived = b.finish();

        let mut clocks: Vec<Clock> = Vec::new();
        let mut b = TapeBuilder::new(pool, &leaves);
        let mut whens = Vec::new();
        for when in branches {
            let mut out = Vec::new();
            for pb in when {
                let trigger = match pb.trigger {
                    crate::flat::Trigger::Sample { start, period } => {
                        clocks.push(Clock { start, period });
                        BranchTrigger::Clock(clocks.len() - 1)
                    }
                    crate::flat::Trigger::Condition(c) => BranchTrigger::Condition(b.output(c)),
                };
                let mut tb = TapeBuilder::new(pool, &leaves);
                let mut assigns = Vec::new();
                for &(v, value) in &pb.assignments {
                    tb.output(value);
                    match s.slot[v.0 as usize] {
                        Some(Slot::D(k)) => assigns.push(k),
                        _ => {
                            return Err(
                                Diagnostic::error("E0605", "a `when` assigns a variable that is not discrete")
                                    .at(pb.span, "here")
                                    .into(),
                            )
                        }
                    }
                }
                let mut reinits = Vec::new();
                for &(v, sign, value, span) in &pb.reinits {
                    tb.output(value);
                    match s.slot[v.0 as usize] {
                        Some(Slot::Y(k)) if s.differential[k as usize] => reinits.push((k, sign)),
                        _ => {
                            return Err(Diagnostic::error(
                                "E0605",
                                format!(
                                    "`reinit` needs a state, and `{}` is not one",
                                    s.simplified.flat.vars[v.0 as usize].name
                                ),
                            )
                            .at(span, "this variable is not integrated (it has no `der`)")
                            .into())
                        }
                    }
                }
                out.push(Branch {
                    trigger,
                    tape: tb.finish(),
                    assigns,
                    reinits,
                    terminate: pb.terminate.clone(),
                    span: pb.span,
                });
            }
            whens.push(out);
        }
        let conditions = b.finish();
        let mut b = TapeBuilder::new(pool, &leaves);
        for a in &s.simplified.flat.asserts {
            b.output(a.condition);
        }
        let asserts = b.finish();
        let assert_info = s
            .simplified
            .flat
            .asserts
            .iter()
            .map(|a| AssertInfo {
                message: a.message.clone(),
                span: a.span,
            })
            .collect();
        let initial_flag = s.simplified.flat.initial_flag.and_then(|v| match s.slot[v.0 as usize] {
            Some(Slot::D(k)) => Some(k),
            _ => None,
        });
        let discrete = s
            .vars
            .iter()
            .enumerate()
            .filter(|(_, v)| v.discrete)
            .map(|(i, v)| (v.name.clone(), s.simplified.flat.vars.get(i).and_then(|f| f.start)))
            .collect();
        let span_of: HashMap<RelationId, Span> = s.simplified.flat.relation_spans.iter().copied().collect();
        let relation_spans = relation_list
            .iter()
            .map(|&r| span_of.get(&pool.relation_origin(r)).copied())
            .collect();

        let start = s
            .columns
            .iter()
            .map(|&v| {
                let flat = s.simplified.flat.vars.get(v.0 as usize);
                (flat.and_then(|f| f.start), flat.and_then(|f| f.fixed))
            })
            .collect();
        let nominal = s
            .columns
            .iter()
            .map(|&v| s.simplified.flat.vars.get(v.0 as usize).and_then(|f| f.nominal))
            .collect();
        let column_names: Vec<String> = s.columns.iter().map(|&v| s.vars[v.0 as usize].name.clone()).collect();
        let names = |vs: &[VarId]| vs.iter().map(|&v| s.vars[v.0 as usize].name.clone()).collect();
        let interface = Interface {
            inputs: names(&s.simplified.flat.inputs),
            outputs: names(&s.simplified.flat.outputs),
        };
        let report = report(&s, &column_names);
        let warnings = state_warnings(&s);
        let (output_tape, initial, initial_jac_tape, initial_jac) =
            side.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        let params = s
            .simplified
            .flat
            .params
            .iter()
            .map(|p| ParamInfo {
                name: p.name.clone(),
                dim: p.dim,
                structural: p.structural,
                boolean: p.boolean,
                default: p.value,
                span: p.span,
            })
            .collect();
        Ok(CompiledModel {
            name: s.simplified.flat.name.clone(),
            experiment: s.simplified.flat.experiment.clone(),
            // Moved in below, once nothing borrows it.
            pool: ExprPool::default(),
            params,
            param_order,
            column_names,
            differential: s.differential.clone(),
            start,
            nominal,
            derived,
            residual,
            row_spans,
            jacobian,
            jac_entries,
            col_start,
            row_index,
            relations,
            roots,
            // Moved in below, with the names.
            outputs: Vec::new(),
            output_tape,
            initial,
            initial_jac_tape,
            initial_jac,
            initial_spans,
            discrete,
            clocks,
            conditions,
            whens,
            asserts,
            assert_info,
            initial_flag,
            relation_spans,
            report,
            warnings,
            interface,
        })
    })?;
    compiled.pool = std::mem::take(&mut s.simplified.flat.pool);
    // The flat variables' names move into the outputs once nothing reads them:
    // a copy of a million names is memory at the compile's peak.
    compiled.outputs = std::mem::take(&mut s.simplified.flat.vars)
        .into_iter()
        .map(|v| OutputInfo {
            name: v.name,
            dim: v.dim,
            span: v.span,
            hidden: v.hidden,
        })
        .collect();
    Ok(compiled)
}

fn report(s: &Structured, column_names: &[String]) -> StructureReport {
    let var = |v: u32| {
        s.vars
            .get(v as usize)
            .map_or_else(|| format!("v{v}"), |x| x.name.clone())
    };
    let param = |p: u32| {
        s.simplified
            .flat
            .params
            .get(p as usize)
            .map_or_else(|| format!("p{p}"), |x| x.name.clone())
    };
    let equations = s
        .rows
        .iter()
        .map(|&r| crate::dump::expr(s.pool(), s.equations[r].residual, &var, &param))
        .collect();
    // A state the model asked for or against by `stateSelect` says so.
    let flat_vars = &s.simplified.flat.vars;
    let pick = |want: bool| {
        column_names
            .iter()
            .zip(&s.columns)
            .zip(&s.differential)
            .filter(|(_, &d)| d == want)
            .map(
                |((n, v), _)| match flat_vars.get(v.0 as usize).map(|f| f.state_select) {
                    Some(choice) if want && choice != StateSelect::Default => {
                        format!("{n} (stateSelect = {})", choice.name())
                    }
                    _ => n.clone(),
                },
            )
            .collect()
    };
    StructureReport {
        flat_equations: s.simplified.flat.equations.len() + s.simplified.removed,
        flat_variables: s.simplified.flat.vars.len(),
        aliases_removed: s.simplified.removed,
        states: pick(true),
        algebraic: pick(false),
        differentiated: s
            .differentiated()
            .into_iter()
            .map(|(e, times)| (s.equations[e].span, s.equations[e].origin.to_string(), times))
            .collect(),
        dummy_derivatives: s.dummies().map(|v| v.name.clone()).collect(),
        blocks: s.blocks.len(),
        largest_block: s.blocks.iter().copied().max().unwrap_or(0),
        equations,
    }
}

/// `stateSelect = never` that could not be honoured, and start values that fix
/// nothing: the variable had `der` but index reduction made
/// its derivative a dummy, so another variable of its constraint is the state.
/// (A start value on an algebraic variable is only a guess, as in Modelica.)
fn state_warnings(s: &Structured) -> Diagnostics {
    let flat = &s.simplified.flat;
    let states: Vec<&str> = s
        .columns
        .iter()
        .zip(&s.differential)
        .filter(|(_, &d)| d)
        .map(|(&v, _)| s.vars[v.0 as usize].name.as_str())
        .collect();
    let mut out = Diagnostics::new();
    for (i, var) in flat.vars.iter().enumerate() {
        let state = s.vars[i].derivative.is_some_and(|d| !s.vars[d.0 as usize].dummy);
        if state && s.vars[i].kept && var.state_select == StateSelect::Never {
            out.push(
                Diagnostic::warning(
                    "W0510",
                    format!("`{}` is a state despite `stateSelect = never`", var.name),
                )
                .at(
                    var.span,
                    "no other variable of its constraints could be integrated instead",
                ),
            );
        }
        let demoted = s.vars[i].derivative.is_some_and(|d| s.vars[d.0 as usize].dummy);
        if demoted && var.start.is_some() && var.fixed != Some(false) {
            out.push(
                Diagnostic::warning("W0501", format!("the start value of `{}` is not used", var.name))
                    .at(
                        var.start_span.unwrap_or(var.span),
                        "index reduction made this variable algebraic",
                    )
                    .with_label(var.span, "declared here")
                    .with_note(format!(
                        "its constraint with other variables leaves it no freedom; the states are: {}",
                        states.join(", ")
                    ))
                    .with_help("give start values to the states instead, or `fixed = false` to mark this one a guess"),
            );
        }
    }
    out
}

/// `fixed = true` on a variable that is no state: the equations determine it, so
/// its start value is one equation too many at initialization (in Modelica, too).
fn fixed_algebraic(s: &Structured) -> Diagnostics {
    let flat = &s.simplified.flat;
    let fixed: HashMap<VarId, usize> = flat
        .vars
        .iter()
        .enumerate()
        .filter(|&(i, v)| {
            let sv = &s.vars[i];
            v.fixed == Some(true) && sv.kept && !sv.discrete && sv.derivative.is_none() && sv.integral.is_none()
        })
        .map(|(i, _)| (VarId(i as u32), i))
        .collect();
    let mut out = Diagnostics::new();
    if fixed.is_empty() {
        return out;
    }
    // The first equation that reads each such variable, to show what determines it.
    let mut reader: HashMap<VarId, Span> = HashMap::default();
    for eq in &s.equations {
        for (v, _) in s.pool().variables(eq.residual) {
            if fixed.contains_key(&v) {
                reader.entry(v).or_insert(eq.span);
            }
        }
    }
    let mut flagged: Vec<usize> = fixed.into_values().collect();
    flagged.sort_unstable();
    for i in flagged {
        let var = &flat.vars[i];
        let mut d = Diagnostic::error(
            "E0608",
            format!(
                "initialization is over-determined: `{}` has `fixed = true` but is not a state",
                var.name
            ),
        )
        .at(var.start_span.unwrap_or(var.span), "this start value is fixed");
        if let Some(&span) = reader.get(&VarId(i as u32)) {
            d = d.with_label(span, "but this equation determines it");
        }
        out.push(d.with_help("drop `fixed = true` to make the start value a guess, or remove the equation"));
    }
    out
}

/// Rewrites initial equations, `when` branches and `assert`s in terms of the
/// unknowns IDA keeps.
fn substitute_solved_everywhere(s: &mut Structured) {
    let flat = &mut s.simplified.flat;
    let mut memo: HashMap<ExprId, ExprId> = HashMap::default();
    let (vars, solved) = (&s.vars, &s.solved);
    // Initial equations may read `der(x)` whose derivative variable was eliminated.
    let mut map = |_: &mut ExprPool, node: Node| match node {
        Node::Var(v) | Node::Pre(v) => solved.get(&v).copied(),
        Node::Der(x) => vars[x.0 as usize].derivative.and_then(|d| solved.get(&d).copied()),
        _ => None,
    };
    let mut sub = |pool: &mut ExprPool, e: ExprId| pool.substitute(e, &mut map, &mut memo);
    for eq in &mut flat.initial_equations {
        eq.residual = sub(&mut flat.pool, eq.residual);
    }
    for when in &mut flat.whens {
        for b in &mut when.branches {
            if let crate::flat::Trigger::Condition(c) = b.trigger {
                b.trigger = crate::flat::Trigger::Condition(sub(&mut flat.pool, c));
            }
            for a in b.assignments.iter_mut().chain(b.reinits.iter_mut()) {
                a.1 = sub(&mut flat.pool, a.1);
            }
        }
    }
    for a in &mut flat.asserts {
        a.condition = sub(&mut flat.pool, a.condition);
    }
}

/// Relations the residuals, outputs, `when` clauses and `assert`s read, directly or inside
/// other relations, numbered densely.
fn reachable_relations(s: &Structured, outputs: &[ExprId]) -> Vec<RelationId> {
    let pool = s.pool();
    let mut seen: HashMap<RelationId, ()> = HashMap::default();
    let mut list = Vec::new();
    let mut pending: Vec<ExprId> = s.rows.iter().map(|&r| s.equations[r].residual).collect();
    pending.extend_from_slice(outputs);
    pending.extend(s.simplified.flat.initial_equations.iter().map(|e| e.residual));
    for when in &s.simplified.flat.whens {
        for b in &when.branches {
            if let crate::flat::Trigger::Condition(c) = b.trigger {
                pending.push(c);
            }
            pending.extend(b.assignments.iter().chain(&b.reinits).map(|a| a.1));
        }
    }
    pending.extend(s.simplified.flat.asserts.iter().map(|a| a.condition));
    // One traversal over all roots, then one over the operands of the relations it
    // found: outputs that share a long chain of solved variables walk it once.
    while !pending.is_empty() {
        let mut operands = Vec::new();
        pool.postorder(&pending, |id| {
            if let Node::Relation(r) = pool.node(id) {
                if seen.insert(r, ()).is_none() {
                    list.push(r);
                    let rel = pool.relation(r);
                    operands.push(rel.lhs);
                    operands.push(rel.rhs);
                }
            }
        });
        pending = operands;
    }
    list
}

/// `Some((t_event, rising))` when a relation compares `time` with parameters only:
/// such events are scheduled, never searched for.
fn time_event(pool: &ExprPool, lhs: ExprId, rhs: ExprId) -> Option<(ExprId, bool)> {
    let params_only = |e: ExprId| {
        let mut ok = true;
        pool.postorder(&[e], |id| {
            if matches!(
                pool.node(id),
                Node::Var(_) | Node::Der(_) | Node::Time | Node::Relation(_)
            ) {
                ok = false;
            }
        });
        ok
    };
    match (pool.node(lhs), pool.node(rhs)) {
        (Node::Time, _) if params_only(rhs) => Some((rhs, true)),
        (_, Node::Time) if params_only(lhs) => Some((lhs, false)),
        _ => None,
    }
}

/// A `when` branch ready for lowering: assignments in dependency order with the
/// new values of earlier assignments substituted in, so one tape run computes the
/// whole branch from the values before the event; reinit targets resolved through
/// aliases.
struct PendingBranch {
    trigger: crate::flat::Trigger,
    assignments: Vec<(VarId, ExprId)>,
    reinits: Vec<(VarId, f64, ExprId, Span)>,
    terminate: Option<(String, Span)>,
    span: Span,
}

fn when_branches(
    pool: &mut ExprPool,
    whens: &[crate::flat::FlatWhen],
    alias: &[Alias],
) -> Result<Vec<Vec<PendingBranch>>, Diagnostics> {
    let mut out = Vec::new();
    for when in whens {
        let mut branches = Vec::new();
        for b in &when.branches {
            let mut pending: Vec<(VarId, ExprId, Span)> = b.assignments.clone();
            let mut done: HashMap<VarId, ExprId> = HashMap::default();
            let mut ordered = Vec::new();
            while !pending.is_empty() {
                let assigned: Vec<VarId> = pending.iter().map(|a| a.0).collect();
                let ready = pending.iter().position(|&(_, value, _)| {
                    pool.variables(value)
                        .iter()
                        .all(|(v, _)| !assigned.contains(v) || done.contains_key(v))
                });
                let Some(i) = ready else {
                    return Err(Diagnostic::error(
                        "E0606",
                        "the assignments of this `when` branch depend on each other in a cycle",
                    )
                    .at(pending[0].2, "part of the cycle")
                    .with_help("use `pre(x)` for the value before the event")
                    .into());
                };
                let (v, value, _) = pending.remove(i);
                let mut map = |_: &mut ExprPool, node: Node| match node {
                    Node::Var(u) => done.get(&u).copied(),
                    _ => None,
                };
                let value = pool.substitute(value, &mut map, &mut HashMap::default());
                done.insert(v, value);
                ordered.push((v, value));
            }
            let reinits = b
                .reinits
                .iter()
                .map(|&(v, value, span)| match alias[v.0 as usize] {
                    Alias::Of { sign, rep } => (rep, sign, value, span),
                    _ => (v, 1.0, value, span),
                })
                .collect();
            branches.push(PendingBranch {
                trigger: b.trigger,
                assignments: ordered,
                reinits,
                terminate: b.terminate.clone(),
                span: b.span,
            });
        }
        out.push(branches);
    }
    Ok(out)
}

/// Orders parameters so that each derived one follows the parameters it reads;
/// a cycle is an error naming the parameters in it.
fn param_order(s: &Structured) -> Result<Vec<ParamId>, Diagnostics> {
    let flat = &s.simplified.flat;
    let n = flat.params.len();
    let deps: Vec<Vec<usize>> = flat
        .params
        .iter()
        .map(|p| {
            let mut d = Vec::new();
            flat.pool.postorder(&[p.value], |id| {
                if let Node::Param(q) = flat.pool.node(id) {
                    d.push(q.0 as usize);
                }
            });
            d
        })
        .collect();
    let comps = crate::graph::tarjan(&deps);
    let mut order = Vec::with_capacity(n);
    for comp in comps {
        let cyclic = comp.len() > 1 || deps[comp[0]].contains(&comp[0]);
        if cyclic {
            let names: Vec<&str> = comp.iter().map(|&p| flat.params[p].name.as_str()).collect();
            let p = &flat.params[comp[0]];
            return Err(Diagnostic::error(
                "E0601",
                format!("parameters depend on each other in a cycle: {}", names.join(", ")),
            )
            .at(p.span, "part of the cycle")
            .into());
        }
        order.push(ParamId(comp[0] as u32));
    }
    Ok(order)
}
