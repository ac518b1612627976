//! The statements of Dörr et al. (2022), Sections 3.1 and 4.1, about the simulated
//! step responses of the published PID sets (Tables 3 and 4), each asserted on the
//! model of examples/eha as it stands. A statement the model does not reproduce is
//! ignored with the measured figures; docs/eha.md lists them in its claims table.

use std::path::PathBuf;

use ehac::{CompileOptions, Model, SimOptions};
use ehac_optimize::criteria::{Criteria, FinalValue, Signals, Step};

/// The criteria of one published set: 5 mm step, noise seed 1, 0.5 s on the
/// studies' 0.5 ms grid; settling in a 10 % band from the step, overshoot over the
/// setpoint (the response ends in a limit cycle, so Eq. 10's "settled final position"
/// would be whatever the last sample is).
struct Response {
    itse: f64,
    rise: f64,
    settling: f64,
    overshoot: f64,
    noise: f64,
    /// Mean position over 0.2–0.5 s (m).
    late_mean: f64,
    /// Largest distance from the setpoint over 0.2–0.5 s (m).
    late_swing: f64,
}

fn response(set: &str) -> Response {
    response_with(set, &[])
}

/// A published set with some parameters of the model changed.
fn response_with(set: &str, changes: &[(&str, f64)]) -> Response {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha");
    let load = set.split('-').next().unwrap();
    let mut m = Model::compile_file(&dir.join(format!("{load}.eham")), &CompileOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    m.set_file(&dir.join(format!("pid/{set}.params")))
        .unwrap_or_else(|e| panic!("{}", e.render()));
    for (name, value) in changes {
        m.set(name, *value).unwrap_or_else(|e| panic!("{}", e.render()));
    }
    let r = m
        .simulate(&SimOptions {
            interval: Some(0.5e-3),
            ..SimOptions::default()
        })
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let signals = Signals {
        output: "eha.x".into(),
        setpoint: Some("eha.x_set".into()),
        control: Some("eha.cu.pid.u".into()),
    };
    let step = Step {
        time: 0.0,
        from: 0.0,
        to: 0.005,
    };
    let v = Criteria::standard(step, signals, 0.1, FinalValue::Setpoint)
        .evaluate(&r)
        .unwrap_or_else(|e| panic!("{e}"));
    let x = r.column("eha.x").unwrap();
    let late: Vec<f64> = r
        .time
        .iter()
        .zip(&x)
        .filter(|(t, _)| **t >= 0.2)
        .map(|(_, x)| *x)
        .collect();
    Response {
        itse: v[0],
        rise: v[1],
        settling: v[2],
        overshoot: v[3],
        noise: v[4],
        late_mean: late.iter().sum::<f64>() / late.len() as f64,
        late_swing: late.iter().map(|x| (x - 0.005).abs()).fold(0.0, f64::max),
    }
}

const INERTIA: [&str; 4] = ["inertia-zn", "inertia-itse", "inertia-rise", "inertia-overshoot"];
const SPRING: [&str; 4] = ["spring-zn", "spring-itse", "spring-rise", "spring-noise"];

#[test]
fn ziegler_nichols_overshoots_most_on_each_load() {
    // 3.1: "While there is a strong overshoot in Ziegler and Nichols, as expected ..."
    for sets in [INERTIA, SPRING] {
        let zn = response(sets[0]);
        for set in &sets[1..] {
            let other = response(set);
            assert!(
                zn.overshoot > other.overshoot,
                "{}: overshoot {} not above {set}'s {}",
                sets[0],
                zn.overshoot,
                other.overshoot
            );
        }
    }
}

#[test]
fn the_noise_set_has_the_lowest_controller_noise() {
    // Table 4's second loop optimizes the noise of the controller output (Eq. 11).
    let noise = response("spring-noise").noise;
    for set in &SPRING[..3] {
        let other = response(set).noise;
        assert!(noise < other, "spring-noise {noise} rpm not below {set}'s {other}");
    }
}

#[test]
fn the_optimized_sets_settle_within_the_run() {
    // 3.1: the three optimizations "show a local Pareto-optimum", their responses
    // settling. Reproduced in the paper's 10 % band; in a 2 % band only the inertia's
    // overshoot and the spring's noise set settle (48 and 65 ms), the ITSE and rise-time
    // sets end in a limit cycle of about +-0.3 mm at 58 Hz that the torque limit
    // sustains (docs/eha.md).
    for set in [
        "inertia-itse",
        "inertia-rise",
        "inertia-overshoot",
        "spring-itse",
        "spring-rise",
        "spring-noise",
    ] {
        let r = response(set);
        assert!(r.settling < 0.4, "{set} settles at {} s", r.settling);
    }
}

#[test]
#[ignore = "not reproduced: mean position over 0.2-0.5 s is 4.996 mm (spring ZN) and \
            4.958 mm (spring rise time), within the 58 Hz limit cycle's asymmetry, as the \
            spring ITSE set's 4.944 mm; see docs/eha.md"]
fn spring_zn_and_rise_time_sets_keep_a_permanent_deviation() {
    // 3.1 / 4.1: "a permanent deviation occurs due to the constant force of the
    // compressed spring" (small integral part).
    for set in ["spring-zn", "spring-rise"] {
        let r = response(set);
        assert!(
            (r.late_mean - 0.005).abs() > 0.1e-3,
            "{set}: mean position {} m after 0.2 s",
            r.late_mean
        );
    }
}

#[test]
#[ignore = "not reproduced: every set of a load rises in the same 23.8 ms (inertia) / \
            24.2 ms (spring), limited by the 3000 rpm speed demand; see docs/eha.md"]
fn the_rise_time_sets_rise_fastest() {
    for (rise_set, sets) in [("inertia-rise", INERTIA), ("spring-rise", SPRING)] {
        let rise = response(rise_set).rise;
        for set in sets.iter().filter(|s| **s != rise_set) {
            let other = response(set).rise;
            assert!(rise < 0.98 * other, "{rise_set} rises in {rise} s, {set} in {other} s");
        }
    }
}

#[test]
fn the_published_sets_track_the_step() {
    // Whatever the limit cycle, every set reaches the 5 mm setpoint on average and
    // its ITSE stays within a factor of three of the best set of its load (the sets
    // that settle, inertia overshoot and spring noise, have about half the ITSE of
    // those in the limit cycle): the comparisons above are between working loops.
    for sets in [INERTIA, SPRING] {
        let all: Vec<Response> = sets.iter().map(|s| response(s)).collect();
        let best = all.iter().map(|r| r.itse).fold(f64::MAX, f64::min);
        for (set, r) in sets.iter().zip(&all) {
            assert!((r.late_mean - 0.005).abs() < 0.1e-3, "{set}: mean {} m", r.late_mean);
            assert!(r.itse < 3.0 * best, "{set}: ITSE {} vs best {best}", r.itse);
        }
    }
}

#[test]
fn the_calibration_experiment_measures_the_oscillation_it_targets() {
    // examples/eha/calibration.toml: P-only at the paper's Ku = 23 000 rpm/mm, a
    // 0.1 mm step. The study's criteria read the period and growth of the oscillation.
    // Kp = 23 000 is three times the linear loop's ultimate gain (8 030, eha_loop.rs):
    // the swing grows until the torque limit bounds it, and the study sees a steady
    // cycle (growth near 0) at a period three times the paper's Tu. That is why this
    // closed-loop experiment cannot calibrate the linear loop (docs/eha.md).
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha");
    let study = ehac_optimize::Study::load(&dir.join("calibration.toml")).unwrap_or_else(|e| panic!("{e}"));
    let m = Model::compile_file(&study.model, &study.compile).unwrap_or_else(|e| panic!("{}", e.render()));
    let r = m.simulate(&study.sim).unwrap_or_else(|e| panic!("{}", e.render()));
    let v = study.criteria.evaluate(&r).unwrap_or_else(|e| panic!("{e}"));
    let (period, growth) = (
        v[study.criteria.index("period").unwrap()],
        v[study.criteria.index("growth").unwrap()],
    );
    assert!(growth.abs() < 0.05, "growth per cycle {growth}");
    assert!(period > 2.0 * 5.797e-3 && period < 0.05, "period {period} s");
}

#[test]
fn only_the_sets_well_below_the_ultimate_gain_settle_in_a_narrow_band() {
    // The linear loop's Ku is 8 013 (inertia) and 9 495 rpm/mm (spring, eha_loop.rs).
    // The inertia overshoot (Kp 6 168) and spring noise (6 441) sets stay within 2 % of
    // the step after 0.2 s; the ITSE and rise-time sets (0.8-1.2 Ku) keep the 58 Hz
    // cycle of about +-0.3 mm.
    for set in ["inertia-overshoot", "spring-noise"] {
        let swing = response(set).late_swing;
        assert!(swing < 0.1e-3, "{set}: {swing} m from the setpoint after 0.2 s");
    }
    for set in ["inertia-itse", "inertia-rise", "spring-itse", "spring-rise"] {
        let swing = response(set).late_swing;
        assert!(swing > 0.2e-3, "{set}: only {swing} m from the setpoint after 0.2 s");
    }
}

#[test]
fn the_torque_limit_sustains_the_limit_cycle() {
    // The inertia ITSE set (Kp 7 828, just below Ku) is linearly stable: with the
    // torque, current and voltage limits lifted it settles within 2 % of the step; with
    // the Appendix's limits (the test above) it keeps the cycle the 5 mm step excites.
    let lifted = [("eha.pe.M_max", 2000.0), ("eha.pe.i_max", 2000.0), ("eha.pe.v_dc", 1e5)];
    for set in ["inertia-itse", "spring-itse"] {
        let swing = response_with(set, &lifted).late_swing;
        assert!(
            swing < 0.1e-3,
            "{set}, limits lifted: {swing} m from the setpoint after 0.2 s"
        );
    }
}
