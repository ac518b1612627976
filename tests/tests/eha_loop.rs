//! The EHA's position loop measured as an engineer measures a servo: a sine on the
//! speed demand (the CU's test signal, PID gains at 0) and the filtered position the
//! PID samples, fitted at the sine's frequency. With the PID's sample-and-hold (half a
//! period of delay) this is the P-only loop per unit of Kp, `L(jω)/Kp` in mm per rpm;
//! where its phase crosses −180° lie the linear loop's ultimate gain and period. The
//! closed-loop P-only experiment cannot find them on this plant (friction holds a small
//! step, the torque limit bounds a large one), so the studies take Ku and Tu from here;
//! docs/eha.md, "The loop, element by element", has the figures.

use std::f64::consts::PI;
use std::path::PathBuf;

use ehac::{CompileOptions, Model, SimOptions, SimResult};

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha")
}

fn compile(load: &str) -> Model {
    Model::compile_file(&examples().join(format!("{load}.eham")), &CompileOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()))
}

fn set(model: &mut Model, values: &[(&str, f64)]) {
    for (name, value) in values {
        model
            .set(name, *value)
            .unwrap_or_else(|e| panic!("{name}: {}", e.render()));
    }
}

/// Complex number as (re, im).
type Phasor = (f64, f64);

fn div(a: Phasor, b: Phasor) -> Phasor {
    let n = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / n, (a.1 * b.0 - a.0 * b.1) / n)
}

fn mul(a: Phasor, b: Phasor) -> Phasor {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

/// The phasor of `y` at frequency `f` (the coefficient of `sin` + j that of `cos`),
/// by least squares on sin, cos, an offset and a ramp (the position moves on at the
/// bias speed).
fn phasor(t: &[f64], y: &[f64], f: f64) -> Phasor {
    let w = 2.0 * PI * f;
    let rows = t.iter().map(|&t| [(w * t).sin(), (w * t).cos(), 1.0, t]);
    let mut a = [[0.0; 5]; 4];
    for (row, &y) in rows.zip(y) {
        for i in 0..4 {
            for j in 0..4 {
                a[i][j] += row[i] * row[j];
            }
            a[i][4] += row[i] * y;
        }
    }
    // Gaussian elimination; the normal matrix is positive definite.
    for k in 0..4 {
        let pivot = a[k];
        for row in a.iter_mut().skip(k + 1) {
            let r = row[k] / pivot[k];
            for (x, p) in row.iter_mut().zip(pivot).skip(k) {
                *x -= r * p;
            }
        }
    }
    let mut c = [0.0; 4];
    for k in (0..4).rev() {
        c[k] = (a[k][4] - (k + 1..4).map(|j| a[k][j] * c[j]).sum::<f64>()) / a[k][k];
    }
    (c[0], c[1])
}

const BIAS_RPM: f64 = 300.0;
const SINE_RPM: f64 = 20.0;
const PID_TS: f64 = 0.5e-3;
const RPM: f64 = 2.0 * PI / 60.0;

/// Signals over whole periods from 0.06 s (past the run-up to the bias speed).
fn run(model: &mut Model, f: f64, outputs: &[&str]) -> (SimResult, Vec<usize>) {
    set(model, &[("eha.cu.f_sine", f)]);
    let stop = 0.06 + (0.1 * f).ceil() / f;
    let r = model
        .simulate(&SimOptions {
            stop: Some(stop),
            interval: Some(2e-5),
            outputs: outputs.iter().map(|s| s.to_string()).collect(),
            ..SimOptions::default()
        })
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let window = (0..r.time.len()).filter(|&k| r.time[k] >= 0.06 - 1e-9).collect();
    (r, window)
}

fn column(r: &SimResult, name: &str, window: &[usize]) -> Vec<f64> {
    let c = r.column(name).unwrap_or_else(|| panic!("no {name}"));
    window.iter().map(|&k| c[k]).collect()
}

/// The model with the PID off and the test signal on.
fn open_loop(load: &str, readings: &[(&str, f64)]) -> Model {
    let mut m = compile(load);
    set(
        &mut m,
        &[
            ("eha.cu.Kp", 0.0),
            ("eha.cu.Ki", 0.0),
            ("eha.cu.Kd", 0.0),
            ("eha.cu.noise", 0.0),
            ("eha.step", 0.0),
            ("eha.cu.n_bias", BIAS_RPM * RPM),
            ("eha.cu.n_sine", SINE_RPM * RPM),
        ],
    );
    set(&mut m, readings);
    m
}

/// `L(j 2π f)/Kp` in mm of filtered position per rpm of PID output.
fn loop_per_kp(model: &mut Model, f: f64) -> Phasor {
    let (r, window) = run(model, f, &["eha.cu.x_filtered", "eha.cu.n_set"]);
    let t: Vec<f64> = window.iter().map(|&k| r.time[k]).collect();
    let x = phasor(&t, &column(&r, "eha.cu.x_filtered", &window), f);
    let n = phasor(&t, &column(&r, "eha.cu.n_set", &window), f);
    let hold = 2.0 * PI * f * PID_TS / 2.0;
    let l = div(x, n);
    // m per rad/s -> mm per rpm, and the hold's delay.
    mul((l.0 * 1e3 * RPM, l.1 * 1e3 * RPM), (hold.cos(), -hold.sin()))
}

/// Ku (rpm/mm) and Tu (s): the first crossing of −180° above 40 Hz, bisected in frequency.
fn ultimate(load: &str, readings: &[(&str, f64)]) -> (f64, f64) {
    let mut m = open_loop(load, readings);
    // Below the crossing the phase of −L is positive (the loop lags less than 180°).
    let mut above = |f: f64| {
        let l = loop_per_kp(&mut m, f);
        (-l.1).atan2(-l.0) > 0.0
    };
    let mut lo = 40.0;
    let mut hi = lo;
    while above(hi) {
        lo = hi;
        hi += 20.0;
        assert!(hi < 600.0, "{load}: no phase crossing below 600 Hz");
    }
    while hi - lo > 0.5 {
        let mid = 0.5 * (lo + hi);
        if above(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let f = 0.5 * (lo + hi);
    let l = loop_per_kp(&mut m, f);
    (1.0 / l.0.hypot(l.1), 1.0 / f)
}

fn study_ultimate(file: &str) -> (f64, f64) {
    let study = ehac_optimize::Study::load(&examples().join(file)).unwrap_or_else(|e| panic!("{e}"));
    match (study.zn.ku, study.zn.tu) {
        (Some(ku), Some(tu)) => (ku, tu),
        _ => panic!("{file}: no ku, tu in [ziegler_nichols]"),
    }
}

#[test]
fn the_studies_take_the_measured_ultimate_point() {
    // The linear loop's Ku and Tu as the studies give them ([ziegler_nichols] ku, tu),
    // within 5 %; with the Appendix's 0.63 / 1.23 ms speed filters the same
    // measurement gives Ku = 1 600-1 900 (docs/eha.md).
    for (load, file) in [("inertia", "study-inertia.toml"), ("spring", "study-spring.toml")] {
        let (ku, tu) = ultimate(load, &[]);
        println!(
            "{load}: Ku = {ku:.0} rpm/mm, Tu = {:.2} ms (paper 23 000, 5.797 ms)",
            tu * 1e3
        );
        for f in [file.to_string(), file.replace(".toml", "-reduced.toml")] {
            let (ku_s, tu_s) = study_ultimate(&f);
            assert!(
                (ku / ku_s - 1.0).abs() < 0.05,
                "{load}: Ku {ku} measured, {ku_s} in {f}"
            );
            assert!(
                (tu / tu_s - 1.0).abs() < 0.05,
                "{load}: Tu {tu} measured, {tu_s} in {f}"
            );
        }
    }
}

#[test]
fn the_actual_speed_filter_read_as_milliseconds_leaves_the_speed_loop_resonant() {
    // The speed demand's sine to the motor speed. As shipped (the filters far below the
    // sample period) the speed loop follows with a moderate peak; with the actual speed
    // filter read as 1.23 ms it sits inside a loop of 12° phase margin (200 Hz current
    // loop, 1000 1/s speed gain, 2 kHz sampling) and the response peaks about 5.6-fold
    // near 118 Hz, which makes every published gain set unstable.
    let peak = |readings: &[(&str, f64)]| {
        let mut m = open_loop("inertia", readings);
        let mut best: f64 = 0.0;
        for f in (60..=200).step_by(10) {
            let (r, window) = run(&mut m, f as f64, &["eha.n", "eha.cu.n_set"]);
            let t: Vec<f64> = window.iter().map(|&k| r.time[k]).collect();
            let g = div(
                phasor(&t, &column(&r, "eha.n", &window), f as f64),
                phasor(&t, &column(&r, "eha.cu.n_set", &window), f as f64),
            );
            best = best.max(g.0.hypot(g.1));
        }
        best
    };
    let shipped = peak(&[]);
    let filtered = peak(&[("eha.pe.T_act", 1.23e-3)]);
    assert!(shipped < 2.0, "shipped speed loop peaks {shipped}-fold");
    assert!(
        filtered > 4.0,
        "with T_act = 1.23 ms the speed loop peaks only {filtered}-fold"
    );
}

#[test]
#[ignore = "not reproduced: the linear loop's Ku is 8 013 (inertia) and 9 495 rpm/mm (spring), \
            -65 % and -59 %; Tu 7.42 and 7.65 ms, +28 % and +32 %. Even with an ideal speed \
            chain but for its 1000 1/s gain the inertia's Ku stays below 12 000: the oil \
            column's mode at 259 Hz and the CU's own lags bound it (docs/eha.md)"]
fn the_ultimate_point_is_the_papers_within_a_quarter() {
    for load in ["inertia", "spring"] {
        let (ku, tu) = ultimate(load, &[]);
        assert!((ku / 23_000.0 - 1.0).abs() < 0.25, "{load}: Ku {ku}");
        assert!((tu / 5.797e-3 - 1.0).abs() < 0.25, "{load}: Tu {tu}");
    }
}
