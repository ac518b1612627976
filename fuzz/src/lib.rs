//! One fuzz input: model text, parsed, compiled and simulated for a short time.
//! Any outcome but a panic (or an abort) is a pass: bad input must end in a
//! diagnostic. Shared by the libFuzzer target and the stable mutation driver.

use ehac::{CompileOptions, Model, SimOptions};

/// Runs one input. Large inputs are cut, so that one input stays quick.
pub fn run(data: &[u8]) {
    let data = &data[..data.len().min(64 * 1024)];
    let text = String::from_utf8_lossy(data);
    // Native code for half the inputs, the interpreter (cheaper to set up) for the rest.
    let options = CompileOptions {
        interpreter: data.len() % 2 == 1,
        ..CompileOptions::default()
    };
    let Ok(model) = Model::compile_str("fuzz.eham", &text, &options) else {
        return;
    };
    // A short run over the start of the experiment, on a coarse grid.
    let exp = &model.compiled().experiment;
    let span = (exp.stop - exp.start).clamp(0.0, 1.0);
    let sim = SimOptions {
        stop: Some(exp.start + span.max(1e-3)),
        interval: Some(span.max(1e-3) / 20.0),
        ..SimOptions::default()
    };
    let _ = model.simulate(&sim);
}
