//! Linearization (`Model::linearize`) against analytical linear models: a
//! mass–spring–damper and a series RLC circuit (matrices, poles, frequency
//! response), a pendulum whose `A` depends on where it is taken and whose steady
//! state Newton's method finds, and the EHA's oil-column mode against
//! √(β A² (1/V_a + 1/V_b) / m).

use ehac::faer::{c64, Mat};
use ehac::{Linearization, OperatingPoint, SimOptions};
use ehac_tests::compile;

fn linearize(model: &ehac::Model, point: OperatingPoint) -> Linearization {
    model
        .linearize(point, &SimOptions::default())
        .unwrap_or_else(|e| panic!("linearization failed:\n{}", e.render()))
}

/// `|a - b| <= tol * scale` entry by entry.
fn assert_matrix(name: &str, got: &Mat<f64>, want: &[&[f64]], tol: f64) {
    assert_eq!(got.nrows(), want.len(), "{name}: rows");
    for (i, row) in want.iter().enumerate() {
        assert_eq!(got.ncols(), row.len(), "{name}: columns");
        for (j, &w) in row.iter().enumerate() {
            let g = got[(i, j)];
            assert!(
                (g - w).abs() <= tol * w.abs().max(1.0),
                "{name}[{i},{j}] = {g:e}, expected {w:e}"
            );
        }
    }
}

/// The eigenvalues of `lin`, each within `tol` (relative) of one of `want`.
fn assert_poles(lin: &Linearization, want: &[c64], tol: f64) {
    let modes = lin.modes().expect("eigenvalues");
    assert_eq!(modes.len(), want.len(), "number of eigenvalues");
    for w in want {
        let nearest = modes
            .iter()
            .map(|m| (m.eigenvalue - w).norm() / w.norm().max(1e-300))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= tol, "no eigenvalue near {w}: modes {modes:?}");
    }
}

/// `|G(jω) - want(ω)| <= tol |want(ω)|` at frequencies around the poles.
fn assert_response(lin: &Linearization, omegas: &[f64], want: impl Fn(f64) -> c64, tol: f64) {
    let got = lin.frequency_response(0, 0, omegas);
    for (&w, g) in omegas.iter().zip(got) {
        let e = want(w);
        assert!((g - e).norm() <= tol * e.norm(), "G(j{w}) = {g}, expected {e}");
    }
}

// m = 1 kg, c = 100 N/m, d = 2 N s/m: w0 = 10 rad/s, zeta = 0.1. The force is the
// input, the position the output.
const MSD: &str = r#"
model MSD
  input F: Force
  output x: Length
  mass = Mass(m = 1 kg, L = 0.2 m, s.start = 1.7 m, v.start = 0 m/s)
  spring = TranslationalSpring(c = 100 N/m, s_rel0 = 1 m)
  damper = TranslationalDamper(d = 2 N*s/m)
  fixed = TranslationalFixed(s0 = 0.5 m)
  force = ForceSource()
equations
  F = 0.5 N
  x = mass.s
connections
  connect(fixed.flange, spring.flange_a, damper.flange_a)
  connect(spring.flange_b, damper.flange_b, mass.flange_a, force.flange)
  connect(F, force.f_ref)
experiment
  stop = 3 s, tolerance = 1e-8
end
"#;

#[test]
fn mass_spring_damper_has_its_analytical_matrices_poles_and_response() {
    let model = compile(MSD);
    let lin = linearize(&model, OperatingPoint::At(0.4));
    let (m, c, d) = (1.0_f64, 100.0_f64, 2.0_f64);
    assert_eq!(lin.inputs, ["F"]);
    assert_eq!(lin.outputs, ["x"]);
    assert!(!lin.outputs_are_states);
    assert_eq!(lin.u, [0.5]);
    // The states are the position (the output keeps its own name) and the speed.
    assert_eq!(lin.states, ["x", "mass.v"]);
    assert_matrix("A", &lin.a, &[&[0.0, 1.0], &[-c / m, -d / m]], 1e-12);
    assert_matrix("B", &lin.b, &[&[0.0], &[1.0 / m]], 1e-12);
    assert_matrix("C", &lin.c, &[&[1.0, 0.0]], 1e-12);
    assert_matrix("D", &lin.d, &[&[0.0]], 1e-12);
    let (w0, zeta) = ((c / m).sqrt(), d / (2.0 * (c * m).sqrt()));
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    assert_poles(&lin, &[c64::new(-zeta * w0, wd), c64::new(-zeta * w0, -wd)], 1e-12);
    for mode in lin.modes().expect("eigenvalues") {
        assert!((mode.natural_frequency - w0).abs() < 1e-12 * w0);
        assert!((mode.damping.expect("a damping ratio") - zeta).abs() < 1e-12);
    }
    let omegas = [0.1, 3.0, 9.9, 10.0, 30.0, 1000.0];
    assert_response(
        &lin,
        &omegas,
        |w| c64::new(1.0, 0.0) / c64::new(c - m * w * w, d * w),
        1e-12,
    );
    // The Bode table: static gain 1/c (-40 dB), -90 degrees at w0, the peak 1/(d w0).
    let bode = lin.bode(0, 0, &[1e-3, w0 / std::f64::consts::TAU, 1e3]);
    assert!((bode[0].1 - 20.0 * (1.0 / c).log10()).abs() < 1e-4, "{bode:?}");
    assert!((bode[1].1 - 20.0 * (1.0 / (d * w0)).log10()).abs() < 1e-9, "{bode:?}");
    assert!((bode[1].2 + 90.0).abs() < 1e-9, "{bode:?}");
    assert!((bode[2].2 + 180.0).abs() < 0.1, "{bode:?}");
}

// R = 10 Ohm, L = 10 mH, C = 100 uF: alpha = R/(2L) = 500 1/s, w0 = 1000 rad/s.
const RLC: &str = r#"
model RLC
  input u: Voltage
  output vc: Voltage
  output i: Current
  source = VoltageSource()
  r = Resistor(R = 10 Ohm)
  l = Inductor(L = 10 mH, i.start = 0 A)
  c = Capacitor(C = 100 uF, v.start = 0 V)
  gnd = Ground()
equations
  u = if time < 1 ms then 0 V else 10 V
  vc = c.v
  i = l.i
connections
  connect(u, source.v_ref)
  connect(source.p, r.p)
  connect(r.n, l.p)
  connect(l.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 20 ms, tolerance = 1e-10
end
"#;

#[test]
fn series_rlc_has_its_analytical_poles_and_transfer_functions() {
    let model = compile(RLC);
    let lin = linearize(&model, OperatingPoint::At(5e-3));
    let (r, l, c) = (10.0_f64, 10e-3_f64, 100e-6_f64);
    let alpha = r / (2.0 * l);
    let w0 = 1.0 / (l * c).sqrt();
    let wd = (w0 * w0 - alpha * alpha).sqrt();
    assert_eq!(lin.u, [10.0], "the input after its step");
    assert_poles(&lin, &[c64::new(-alpha, wd), c64::new(-alpha, -wd)], 1e-12);
    // vc / u = 1 / (LC s^2 + RC s + 1); i / u = C s / (LC s^2 + RC s + 1).
    let den = |w: f64| c64::new(1.0 - l * c * w * w, r * c * w);
    let omegas = [10.0, 500.0, 1000.0, 2000.0, 1e5];
    assert_response(&lin, &omegas, |w| c64::new(1.0, 0.0) / den(w), 1e-10);
    let current = lin.frequency_response(0, 1, &omegas);
    for (&w, g) in omegas.iter().zip(current) {
        let e = c64::new(0.0, c * w) / den(w);
        assert!((g - e).norm() <= 1e-10 * e.norm(), "i/u at {w}: {g}, expected {e}");
    }
    assert_matrix("D", &lin.d, &[&[0.0], &[0.0]], 0.0);
}

// A pendulum with viscous damping, driven by an angular acceleration: its A depends
// on the angle, and its steady state hangs straight down.
const PENDULUM: &str = r#"
model Pendulum
  parameter g: Acceleration = 9.81 m/s^2
  parameter L: Length = 0.5 m
  parameter d: [1/s] = 0.3 1/s
  parameter phi0: Real = 1.2
  input a: [1/s^2]
  output y: Length
  variable phi: Real(start = phi0, fixed = true)
  variable w: [1/s](start = 0 1/s, fixed = true)
equations
  der(phi) = w
  der(w) = -g / L * sin(phi) - d * w + a
  a = 0 1/s^2
  y = L * sin(phi)
experiment
  stop = 2 s, tolerance = 1e-10
end
"#;

#[test]
fn pendulum_linearizes_where_it_is() {
    let model = compile(PENDULUM);
    let (g, l, d) = (9.81, 0.5, 0.3);
    let lin = linearize(&model, OperatingPoint::At(0.7));
    assert_eq!(lin.states, ["phi", "w"]);
    let phi = lin.x[0];
    // The state at the point is the simulation's.
    let result = model
        .simulate(&SimOptions {
            stop: Some(0.7),
            ..SimOptions::default()
        })
        .expect("simulation");
    let simulated = result.final_value("phi").expect("phi");
    assert!(
        (phi - simulated).abs() < 1e-12,
        "phi {phi} against the run's {simulated}"
    );
    assert!((phi - 1.2).abs() > 0.1, "the pendulum has moved");
    assert_matrix("A", &lin.a, &[&[0.0, 1.0], &[-g / l * phi.cos(), -d]], 1e-12);
    assert_matrix("B", &lin.b, &[&[0.0], &[1.0]], 1e-12);
    assert_matrix("C", &lin.c, &[&[l * phi.cos(), 0.0]], 1e-12);
}

/// Newton's method finds the steady state nearest its start: hanging down, with the
/// small-angle poles `s² + d s + g/L = 0`, or upside down, `s² + d s - g/L = 0`.
#[test]
fn pendulum_steady_states_hang_down_or_stand_up_with_their_poles() {
    let mut model = compile(PENDULUM);
    let (g, l, d) = (9.81_f64, 0.5, 0.3);
    model.set("phi0", 0.5).expect("phi0");
    let lin = linearize(&model, OperatingPoint::Steady);
    assert!(
        lin.x[0].abs() < 1e-12 && lin.x[1].abs() < 1e-12,
        "steady state {:?}",
        lin.x
    );
    let w0 = (g / l).sqrt();
    let wd = (w0 * w0 - d * d / 4.0).sqrt();
    assert_poles(&lin, &[c64::new(-d / 2.0, wd), c64::new(-d / 2.0, -wd)], 1e-10);
    model.set("phi0", 2.8).expect("phi0");
    let lin = linearize(&model, OperatingPoint::Steady);
    assert!(
        (lin.x[0] - std::f64::consts::PI).abs() < 1e-12,
        "steady state {:?}",
        lin.x
    );
    let root = (d * d / 4.0 + w0 * w0).sqrt();
    assert_poles(
        &lin,
        &[c64::new(-d / 2.0 + root, 0.0), c64::new(-d / 2.0 - root, 0.0)],
        1e-10,
    );
}

#[test]
fn a_model_without_inputs_and_outputs_gives_the_states_as_outputs() {
    let text = PENDULUM
        .replace("  input a: [1/s^2]\n", "  variable a: [1/s^2]\n")
        .replace("  output y: Length\n", "  variable y: Length\n");
    let lin = linearize(&compile(&text), OperatingPoint::At(0.7));
    assert!(lin.outputs_are_states);
    assert!(lin.inputs.is_empty());
    assert_eq!(lin.outputs, lin.states);
    assert_eq!((lin.b.nrows(), lin.b.ncols()), (2, 0));
    assert_matrix("C", &lin.c, &[&[1.0, 0.0], &[0.0, 1.0]], 0.0);
}

#[test]
fn an_input_that_reads_the_states_is_refused() {
    let text = PENDULUM.replace("  a = 0 1/s^2\n", "  a = -0.1 * w * abs(w)\n");
    let model = compile(&text);
    let e = model
        .linearize(OperatingPoint::At(0.5), &SimOptions::default())
        .expect_err("an input fed back from a state");
    assert_eq!(e.codes(), ["E0750"]);
    let text = e.render();
    assert!(
        text.contains("input `a` is not given by an equation of time and parameters alone"),
        "{text}"
    );
    assert!(text.contains("test.eham:7:"), "points at the declaration: {text}");
}

#[test]
fn a_time_before_the_start_is_refused() {
    let model = compile(PENDULUM);
    for t in [-1.0, f64::NAN] {
        let e = model
            .linearize(OperatingPoint::At(t), &SimOptions::default())
            .expect_err("no such point");
        assert_eq!(e.codes(), ["E0750"]);
    }
}

/// The EHA at 0.2 s of a run of the paper's ITSE gains: its piston and load
/// (m = 4.19 + 11.83 kg) on the two oil columns of the chambers, stiffness
/// β A² (1/V_a + 1/V_b) with the chamber volumes at the piston's position. The
/// pump-port volumes (5 cm³ each) sit behind the lines, whose fluid inertia is
/// small at this frequency: they add to the chambers' compliance and lower the
/// mode by about 2.6 %, to within 0.5 % of the formula with V_a + V_port and
/// V_b + V_port.
#[test]
fn eha_oil_column_mode_is_the_cylinders_hydraulic_stiffness_on_the_moving_mass() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/eha");
    let mut model = ehac::Model::compile_file(&dir.join("inertia.eham"), &ehac::CompileOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    model.set_file(&dir.join("pid/inertia-itse.params")).expect("params");
    let lin = linearize(&model, OperatingPoint::At(0.2));
    let p = |name: &str| model.parameter(name).unwrap_or_else(|| panic!("no parameter {name}"));
    let (beta, area, stroke) = (p("eha.hc.cyl.beta"), p("eha.hc.cyl.A_a"), p("eha.hc.cyl.stroke"));
    let mass = p("eha.hc.piston.m") + p("load.m");
    let s = lin.x[lin
        .states
        .iter()
        .position(|n| n == "eha.hc.piston.s")
        .expect("piston state")];
    let va = p("eha.hc.cyl.V0_a") + area * s;
    let vb = p("eha.hc.cyl.V0_b") + area * (stroke - s);
    let column = |va: f64, vb: f64| (beta * area * area * (1.0 / va + 1.0 / vb) / mass).sqrt();
    let chambers = column(va, vb);
    let v_port = p("eha.port_volume_a.V");
    let with_ports = column(va + v_port, vb + v_port);
    // The mode nearest the chambers' formula, between the motor modes below and
    // the line modes (kHz) above.
    let modes = lin.modes().expect("eigenvalues");
    let mode = modes
        .iter()
        .filter(|m| m.eigenvalue.im > 0.0)
        .min_by(|a, b| {
            (a.natural_frequency - chambers)
                .abs()
                .total_cmp(&(b.natural_frequency - chambers).abs())
        })
        .expect("an oscillating mode");
    let wn = mode.natural_frequency;
    println!("oil column: {wn} rad/s; chambers {chambers}, with the port volumes {with_ports}");
    assert!((wn / chambers - 1.0).abs() < 0.03, "{wn} against {chambers}");
    assert!(wn < chambers, "the port volumes soften the columns");
    assert!((wn / with_ports - 1.0).abs() < 0.005, "{wn} against {with_ports}");
    assert!(mode.damping.expect("damping") < 0.05, "an oil column is lightly damped");
}

#[test]
fn an_output_assigned_at_events_is_refused() {
    let model = compile(
        "model Held\n  output y: Real\n  variable x: Real(start = 1, fixed = true)\nequations\n  der(x) = -x / 1 s\n  when sample(0 s, 0.1 s) then\n    y = x\n  end\nexperiment\n  stop = 1 s\nend\n",
    );
    let e = model
        .linearize(OperatingPoint::At(0.25), &SimOptions::default())
        .expect_err("a sampled output");
    assert_eq!(e.codes(), ["E0750"]);
    assert!(
        e.render().contains("output `y` changes only at events"),
        "{}",
        e.render()
    );
}

#[test]
fn a_model_too_large_for_dense_matrices_is_refused_before_allocating() {
    use std::fmt::Write;
    // 2 001 independent first-order lags: a diagonal ODE form of any size runs, but
    // its n x n matrices would not fit.
    let mut text = String::from("model Lags\n");
    for k in 0..2001 {
        let _ = writeln!(text, "  variable x{k}: Real(start = 1, fixed = true)");
    }
    text.push_str("equations\n");
    for k in 0..2001 {
        let _ = writeln!(text, "  der(x{k}) = -x{k} / 1 s");
    }
    text.push_str("end\n");
    let e = compile(&text)
        .linearize(OperatingPoint::At(0.0), &SimOptions::default())
        .expect_err("too large");
    assert_eq!(e.codes(), ["E0750"]);
    assert!(e.render().contains("2001 unknowns, at most 2000"), "{}", e.render());
}
