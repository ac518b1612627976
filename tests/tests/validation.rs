//! External reference results as a regression suite: one test per case in
//! `tests/data/<case>/` (physics and rule in its CASE.md, origin in PROVENANCE.txt).
//! A failing case panics with the per-signal report; `--nocapture` shows it for
//! passing ones too.

use ehac_tests::validation::{around, check_end_values, check_trajectories, peak};

#[test]
fn translational_sign_convention() {
    let report = check_trajectories(
        "translational_sign_convention",
        &[
            peak("mass1.s"),
            peak("mass1.v"),
            peak("mass2.s"),
            peak("mass2.v"),
            peak("mass3.s"),
            peak("mass3.v"),
        ],
    );
    // The answer is exact (s = t^2/2): CASE.md reads anything above 1e-6 as a
    // sign or initialization bug, however far inside the band.
    for s in &report.signals {
        assert!(
            s.relative() < 1e-6,
            "{}: {:e} of its peak off the exact answer",
            s.name,
            s.relative()
        );
    }
}

#[test]
fn translational_oscillator() {
    check_trajectories(
        "translational_oscillator",
        &[
            peak("damper1.s_rel"),
            peak("damper1.v_rel"),
            peak("mass1.s"),
            // mass1.s oscillates by millimetres about -0.5 m, so its peak band is
            // generous: CASE.md asks to check the oscillation by its own peak too.
            around("mass1.s", -0.5),
            peak("mass1.v"),
        ],
    );
}

#[test]
fn rotational_first() {
    check_trajectories(
        "rotational_first",
        &[
            peak("damper.phi_rel"),
            peak("damper.w_rel"),
            peak("inertia3.phi"),
            peak("inertia3.w"),
        ],
    );
}

#[test]
fn cauer_low_pass() {
    check_trajectories(
        "cauer_low_pass",
        &[peak("C1.v"), peak("C3.v"), peak("C5.v"), peak("L1.i"), peak("L2.i")],
    );
}

#[test]
fn dcpm_start() {
    // The standard DCMotor calls the armature inductor `l`, MSL's machine `la`.
    check_trajectories(
        "dcpm_start",
        &[
            peak("dcpm.la.i").from_result("dcpm.l.i"),
            peak("loadInertia.phi"),
            peak("loadInertia.w"),
        ],
    );
}

#[test]
fn transistor_amplifier() {
    // CASE.md's end-point rule for a run at rtol = 1e-8 (the model's experiment).
    check_end_values("transistor_amplifier", "reference_tend.csv", 1e-6, 1e-5);
}
