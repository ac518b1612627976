//! ehac's compiled tapes as a [`DaeSystem`], for evaluation loops on a fixed state.
//!
//! This mirrors `ehac::sim::System` (private to the `ehac` crate) line for line:
//! the residual is one `Tape::eval`, the Jacobian one `Tape::run` followed by the
//! gather of `dF/dy + cj dF/dy'` per nonzero. Whole simulations never use this
//! type: they go through `ehac::Model::simulate`, the real path.

use ehac_compiler::expr::{EvalContext, ExprId, ParamId, RelationId, VarId};
use ehac_compiler::tape::Inputs;
use ehac_compiler::CompiledModel;
use ehac_solver::{DaeSystem, Sparsity};

pub struct TapeSystem<'m> {
    pub model: &'m CompiledModel,
    pub p: Vec<f64>,
    pub relations: Vec<bool>,
    pub d: Vec<f64>,
    pub pre: Vec<f64>,
    residual_regs: Vec<f64>,
    jacobian_regs: Vec<f64>,
    root_regs: Vec<f64>,
    jac_regs: Vec<(u32, u32)>,
    root_relations: Vec<usize>,
    sparsity: Sparsity,
}

struct Params<'a>(&'a [f64]);

impl EvalContext for Params<'_> {
    fn var(&self, _: VarId) -> f64 {
        f64::NAN
    }
    fn der(&self, _: VarId) -> f64 {
        f64::NAN
    }
    fn param(&self, p: ParamId) -> f64 {
        self.0[p.0 as usize]
    }
    fn time(&self) -> f64 {
        f64::NAN
    }
    fn relation(&self, _: RelationId) -> bool {
        false
    }
}

/// An expression over parameters (start values, event times).
pub fn eval_params(model: &CompiledModel, e: ExprId, p: &[f64]) -> f64 {
    model.pool.as_const(e).unwrap_or_else(|| model.pool.eval(e, &Params(p)))
}

impl<'m> TapeSystem<'m> {
    pub fn new(model: &'m CompiledModel, p: Vec<f64>) -> Self {
        let out = |o: Option<u32>| o.map_or(u32::MAX, |k| model.jacobian.outputs[k as usize]);
        let jac_regs = model.jac_entries.iter().map(|e| (out(e.dy), out(e.dyp))).collect();
        let root_relations = model
            .relations
            .iter()
            .enumerate()
            .filter(|(_, r)| r.root.is_some())
            .map(|(i, _)| i)
            .collect();
        let d: Vec<f64> = model
            .discrete
            .iter()
            .map(|(_, start)| start.map_or(0.0, |e| eval_params(model, e, &p)))
            .collect();
        TapeSystem {
            model,
            relations: vec![false; model.relations.len()],
            pre: d.clone(),
            d,
            p,
            residual_regs: model.residual.scratch(),
            jacobian_regs: model.jacobian.scratch(),
            root_regs: model.roots.scratch(),
            jac_regs,
            root_relations,
            sparsity: Sparsity {
                col_start: model.col_start.clone(),
                row_index: model.row_index.clone(),
            },
        }
    }

    /// Start values (0 where none) as `y`, zeros as `y'`.
    pub fn start(&self) -> (Vec<f64>, Vec<f64>) {
        let y: Vec<f64> = self
            .model
            .start
            .iter()
            .map(|(s, _)| s.map_or(0.0, |e| eval_params(self.model, e, &self.p)))
            .collect();
        let yp = vec![0.0; y.len()];
        (y, yp)
    }

    /// Sets every relation to its value at `(t, y, y')`, as ehac does before a run.
    pub fn set_relations(&mut self, t: f64, y: &[f64], yp: &[f64]) {
        self.model.roots.run(
            &Inputs {
                t,
                y,
                yp,
                p: &self.p,
                relations: &self.relations,
                d: &self.d,
                pre: &self.pre,
            },
            &mut self.root_regs,
        );
        let model = self.model;
        let values: Vec<bool> = model
            .relations
            .iter()
            .map(|rel| {
                let g = match (rel.root, rel.time_event) {
                    (Some(k), _) => self.root_regs[model.roots.outputs[k] as usize],
                    (None, Some((at, rising))) => {
                        let te = eval_params(model, at, &self.p);
                        if rising {
                            t - te
                        } else {
                            te - t
                        }
                    }
                    (None, None) => 0.0,
                };
                rel.op.apply(g, 0.0)
            })
            .collect();
        self.relations = values;
    }
}

impl DaeSystem for TapeSystem<'_> {
    fn size(&self) -> usize {
        self.model.size()
    }

    fn differential(&self) -> Vec<bool> {
        self.model.differential.clone()
    }

    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let inp = Inputs {
            t,
            y,
            yp,
            p: &self.p,
            relations: &self.relations,
            d: &self.d,
            pre: &self.pre,
        };
        self.model.residual.eval(&inp, &mut self.residual_regs, out);
    }

    fn jacobian_sparsity(&self) -> &Sparsity {
        &self.sparsity
    }

    fn jacobian(&mut self, t: f64, y: &[f64], yp: &[f64], cj: f64, values: &mut [f64]) {
        let inp = Inputs {
            t,
            y,
            yp,
            p: &self.p,
            relations: &self.relations,
            d: &self.d,
            pre: &self.pre,
        };
        self.model.jacobian.run(&inp, &mut self.jacobian_regs);
        let regs = &self.jacobian_regs;
        for (v, &(a, b)) in values.iter_mut().zip(&self.jac_regs) {
            let dy = if a == u32::MAX { 0.0 } else { regs[a as usize] };
            let dyp = if b == u32::MAX { 0.0 } else { regs[b as usize] };
            *v = dy + cj * dyp;
        }
    }

    fn root_count(&self) -> usize {
        self.root_relations.len()
    }

    fn roots(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let inp = Inputs {
            t,
            y,
            yp,
            p: &self.p,
            relations: &self.relations,
            d: &self.d,
            pre: &self.pre,
        };
        self.model.roots.run(&inp, &mut self.root_regs);
        for (o, &r) in out.iter_mut().zip(&self.root_relations) {
            let k = self.model.relations[r].root.unwrap_or_default();
            *o = self.root_regs[self.model.roots.outputs[k] as usize];
        }
    }
}

/// Instruction mix of a tape: `loads` (y, y', p, constants, time, relations,
/// discrete), `neg`, `arith` (+ - * /), `other` (powers, functions, selects, tables).
pub fn op_mix(tape: &ehac_compiler::tape::Tape) -> String {
    use ehac_compiler::tape::Op;
    let (mut params, mut consts, mut loads, mut neg, mut arith, mut other) = (0, 0, 0, 0, 0, 0);
    for op in &tape.ops {
        match op {
            Op::P(_) => params += 1,
            Op::Const(_) => consts += 1,
            Op::Y(_) | Op::Yp(_) | Op::Time | Op::Rel(_) | Op::D(_) | Op::Pre(_) => loads += 1,
            Op::Neg(_) => neg += 1,
            Op::Add(..) | Op::Sub(..) | Op::Mul(..) | Op::Div(..) => arith += 1,
            _ => other += 1,
        }
    }
    format!("{} ops: {loads} y/y'/t/discrete loads, {params} parameter loads, {consts} constants, {neg} negations, {arith} + - * /, {other} other", tape.ops.len())
}
