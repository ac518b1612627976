//! What the bench reports about ehac's compiled models, the same for every problem:
//! the compile cost with native code against the interpreter, the system's size,
//! the instruction mix of its tapes, and whether both ways ran alike.

use ehac_compiler::tape::{Op, Tape};

use crate::measure::{median, time, Report};

/// Compiles `reps` times each way, alternating (native code, then the interpreter),
/// and returns the last model of each. Reports the medians `compile` (native) and
/// `compile.interp`, and `jit`, the median per-round difference: what generating
/// native code adds.
pub fn compile_both(
    reps: usize,
    compile: impl Fn(bool) -> Result<ehac::Model, String>,
    r: &mut Report,
) -> Result<(ehac::Model, ehac::Model), String> {
    let (mut native, mut interp, mut jit) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps.max(1) {
        // The previous pair goes first, so that one round never holds four models.
        drop(last.take());
        let (a, model) = time(|| compile(false));
        let model = model?;
        let (b, interpreted) = time(|| compile(true));
        native.push(a);
        interp.push(b);
        jit.push(a - b);
        last = Some((model, interpreted?));
    }
    let (model, interpreted) = last.ok_or("no repetitions")?;
    if !model.is_native() {
        r.set(
            "error.native",
            "no native code was generated: the `ehac` figures are the interpreter's",
        );
    }
    r.set("compile", median(native));
    r.set("compile.interp", median(interp));
    r.set("jit", median(jit));
    Ok((model, interpreted))
}

/// The size of the system IDA sees and of its tapes.
pub fn report_sizes(model: &ehac::Model, r: &mut Report) {
    let compiled = model.compiled();
    r.set("unknowns", compiled.size());
    r.set("states", compiled.differential.iter().filter(|&&d| d).count());
    r.set("nnz", compiled.jac_entries.len());
    r.set("residual_ops", compiled.residual.ops.len());
    r.set("jacobian_ops", compiled.jacobian.ops.len());
    r.set("residual_mix", op_mix(&compiled.residual));
    r.set("jacobian_mix", op_mix(&compiled.jacobian));
    r.set("output_ops", compiled.output_tape.ops.len());
}

/// Instruction mix of a tape: `loads` (y, y', p, constants, time, relations,
/// discrete), `neg`, `arith` (+ - * /), `other` (powers, functions, selects, tables).
fn op_mix(tape: &Tape) -> String {
    let (mut params, mut consts, mut loads, mut neg, mut arith, mut other) = (0, 0, 0, 0, 0, 0);
    for op in &tape.ops {
        match op {
            Op::P(_) => params += 1,
            Op::Const(_) => consts += 1,
            Op::Y(_) | Op::Yp(_) | Op::Time | Op::Cj | Op::Rel(_) | Op::D(_) | Op::Pre(_) => loads += 1,
            Op::Neg(_) => neg += 1,
            Op::Add(..) | Op::Sub(..) | Op::Mul(..) | Op::Div(..) => arith += 1,
            _ => other += 1,
        }
    }
    format!(
        "{} ops: {loads} y/y'/t/discrete loads, {params} parameter loads, {consts} constants, {neg} negations, {arith} + - * /, {other} other",
        tape.ops.len()
    )
}

/// Records `interp.identical`: whether the run on the interpreter took the same
/// steps and calls and produced the same bits as the run on native code.
pub fn compare_runs(native: &ehac::SimResult, interp: &ehac::SimResult, r: &mut Report) {
    let (a, b) = (&native.stats, &interp.stats);
    let same = a.steps == b.steps
        && a.residual_evals == b.residual_evals
        && a.jacobian_evals == b.jacobian_evals
        && a.root_evals == b.root_evals
        && native.events == interp.events
        && native.time == interp.time
        && native.rows == interp.rows;
    r.set("interp.identical", same);
}
