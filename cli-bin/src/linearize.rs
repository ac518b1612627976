//! `ehac linearize`: the matrices of the linear model, its modes, and the frequency
//! response of one input to one output as a table and a Bode plot.

use std::fmt::Write as _;
use std::path::Path;

use ehac::faer::Mat;

use ehac::{Linearization, Mode};

/// Points per decade of the Bode plot and of its table.
const PLOT_PER_DECADE: usize = 50;
const TABLE_PER_DECADE: usize = 4;

/// The report of a linearization: point, matrices, modes.
pub fn report(lin: &Linearization, modes: &[Mode]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "linearized at t = {} s", lin.time);
    if lin.inputs.is_empty() {
        out.push_str("the model declares no inputs: B and D have no columns\n");
    }
    if lin.outputs_are_states {
        out.push_str("the model declares no outputs: the outputs are the states (C = I, D = 0)\n");
    }
    let point = |names: &[String], values: &[f64], out: &mut String| {
        for (n, v) in names.iter().zip(values) {
            let _ = writeln!(out, "  {n} = {v:.9e}");
        }
    };
    out.push_str("states x:\n");
    point(&lin.states, &lin.x, &mut out);
    if !lin.inputs.is_empty() {
        out.push_str("inputs u:\n");
        point(&lin.inputs, &lin.u, &mut out);
    }
    if !lin.outputs_are_states {
        out.push_str("outputs y:\n");
        for n in &lin.outputs {
            let _ = writeln!(out, "  {n}");
        }
    }
    matrix(&mut out, "A", &lin.a, &lin.states, &lin.states);
    matrix(&mut out, "B", &lin.b, &lin.states, &lin.inputs);
    matrix(&mut out, "C", &lin.c, &lin.outputs, &lin.states);
    matrix(&mut out, "D", &lin.d, &lin.outputs, &lin.inputs);
    let _ = writeln!(
        out,
        "eigenvalues of A:\n  {:>14} {:>14}  {:>14} {:>14} {:>10}",
        "real [1/s]", "imag [rad/s]", "wn [rad/s]", "f [Hz]", "damping"
    );
    for m in modes {
        let damping = m.damping.map_or("-".to_string(), |z| format!("{z:.6}"));
        let _ = writeln!(
            out,
            "  {:>14.6e} {:>14.6e}  {:>14.6e} {:>14.6e} {:>10}",
            m.eigenvalue.re,
            m.eigenvalue.im,
            m.natural_frequency,
            m.natural_frequency / std::f64::consts::TAU,
            damping
        );
    }
    out
}

fn matrix(out: &mut String, name: &str, m: &Mat<f64>, rows: &[String], cols: &[String]) {
    if m.ncols() == 0 || m.nrows() == 0 {
        return;
    }
    let _ = writeln!(out, "{name} (rows: {}; columns: {}):", rows.join(", "), cols.join(", "));
    for i in 0..m.nrows() {
        out.push_str(" ");
        for j in 0..m.ncols() {
            let _ = write!(out, " {:>13.6e}", m[(i, j)]);
        }
        out.push('\n');
    }
}

/// The frequency band of a Bode plot in Hz: a decade below the slowest nonzero mode
/// to a decade above the fastest.
pub fn band(modes: &[Mode]) -> (f64, f64) {
    let hz = |m: &Mode| m.natural_frequency / std::f64::consts::TAU;
    let nonzero = modes.iter().filter(|m| m.natural_frequency > 0.0);
    let low = nonzero.clone().map(hz).fold(f64::INFINITY, f64::min);
    let high = nonzero.map(hz).fold(0.0, f64::max);
    if low.is_finite() && high > 0.0 {
        (low / 10.0, high * 10.0)
    } else {
        (1e-2, 1e2)
    }
}

/// `per_decade` logarithmically spaced frequencies from `from` to `to` (Hz).
fn frequencies(from: f64, to: f64, per_decade: usize) -> Vec<f64> {
    let decades = (to / from).log10();
    let n = ((decades * per_decade as f64).ceil() as usize).max(1);
    (0..=n)
        .map(|k| from * 10f64.powf(decades * k as f64 / n as f64))
        .collect()
}

/// The frequency response from input `i` to output `o` over `from..to` Hz: its
/// table (text) and, with `plot`, an SVG Bode plot.
pub fn bode(
    lin: &Linearization,
    (i, o): (usize, usize),
    (from, to): (f64, f64),
    plot: Option<&Path>,
) -> Result<String, String> {
    let title = format!("{} -> {}", lin.inputs[i], lin.outputs[o]);
    let mut out = format!("frequency response {title} at t = {} s:\n", lin.time);
    let _ = writeln!(out, "  {:>14} {:>14} {:>12}", "f [Hz]", "gain [dB]", "phase [deg]");
    for (f, db, deg) in lin.bode(i, o, &frequencies(from, to, TABLE_PER_DECADE)) {
        let _ = writeln!(out, "  {f:>14.6e} {db:>14.6} {deg:>12.4}");
    }
    if let Some(path) = plot {
        let points = lin.bode(i, o, &frequencies(from, to, PLOT_PER_DECADE));
        ehac::plot::bode(&points, &title, path)?;
        let _ = writeln!(out, "plotted to {}", path.display());
    }
    Ok(out)
}
