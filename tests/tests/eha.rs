//! The EHA example (examples/eha): both load cases compile and run the paper's
//! step, and the physics holds: force balance at rest under the spring, pump flow
//! equals the volume the piston displaces plus compression, and the motor torque
//! balances the pump torque and friction at steady state.

use std::path::PathBuf;

use ehac::{CompileOptions, Model, SimOptions, SimResult};

fn model(file: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/eha")
        .join(file);
    Model::compile_file(&path, &CompileOptions::default()).unwrap_or_else(|e| panic!("{}", e.render()))
}

/// A gain the model settles with (the paper's Table 3/4 gains drive it into a limit
/// cycle, see docs/eha.md), noise off, so the end of the run is a steady state.
fn settling(m: &mut Model, stop: f64) -> SimResult {
    for (name, value) in [
        ("eha.cu.Kp", 1000.0),
        ("eha.cu.Ki", 100.0),
        ("eha.cu.Kd", 0.001),
        ("eha.cu.noise", 0.0),
    ] {
        m.set(name, value).unwrap_or_else(|e| panic!("{}", e.render()));
    }
    m.simulate(&SimOptions {
        stop: Some(stop),
        ..SimOptions::default()
    })
    .unwrap_or_else(|e| panic!("{}", e.render()))
}

fn last(r: &SimResult, name: &str) -> f64 {
    r.final_value(name).unwrap_or_else(|| panic!("no output `{name}`"))
}

const AREA: f64 = std::f64::consts::PI * (0.025 * 0.025 - 0.016 * 0.016);

#[test]
fn spring_load_at_rest_balances_pressure_force_spring_and_friction() {
    let mut m = model("spring.eham");
    let r = settling(&mut m, 1.0);
    let x = last(&r, "eha.x");
    assert!((x - 5e-3).abs() < 0.05e-3, "settles near the 5 mm setpoint, at {x}");
    assert!(last(&r, "eha.hc.cyl.v").abs() < 1e-5, "the piston is at rest");
    let hydraulic = (last(&r, "eha.p_a") - last(&r, "eha.p_b")) * AREA;
    let spring = 241.381e3 * x;
    // At rest the regularized Coulomb friction holds whatever is left, up to F_C.
    let residual = hydraulic - spring;
    assert!(
        residual.abs() <= 150.0,
        "pressure force {hydraulic} N vs spring {spring} N: {residual} N exceeds F_C"
    );
    assert!(
        (last(&r, "spring.f") - spring).abs() < 1e-6 * spring,
        "spring force is k x"
    );
}

#[test]
fn motor_torque_balances_pump_torque_and_friction_at_steady_state() {
    let mut m = model("spring.eham");
    let r = settling(&mut m, 1.0);
    let motor = last(&r, "eha.em.pmsm.tau");
    let pump = last(&r, "eha.hp.tau");
    let friction = last(&r, "eha.em.friction.tau");
    assert!(
        (motor - pump - friction).abs() < 1e-3 * motor.abs().max(0.1),
        "motor {motor}, pump {pump}, friction {friction}"
    );
    // Holding the spring needs the pump's pressure torque D dp / 2 pi, within the map's losses.
    let dp = last(&r, "eha.p_a") - last(&r, "eha.p_b");
    let ideal = 4e-6 / (2.0 * std::f64::consts::PI) * dp;
    assert!((pump - ideal).abs() < 0.3, "pump torque {pump} vs ideal {ideal}");
}

#[test]
fn pump_flow_equals_displaced_volume_plus_compression() {
    let mut m = model("inertia.eham");
    let r = settling(&mut m, 0.3);
    let t = &r.time;
    let q = r.column("eha.hp.q").unwrap_or_default();
    let check = r.column("eha.reservoir.check_a.q").unwrap_or_default();
    // Volume delivered into line A: the pump minus what the check valve lets out.
    let delivered: f64 = (1..t.len())
        .map(|k| 0.5 * (q[k] + q[k - 1] - check[k] - check[k - 1]) * (t[k] - t[k - 1]))
        .sum();
    let displaced = AREA * last(&r, "eha.x");
    let beta = 1.448e9;
    let (p0, pa) = (2e5, last(&r, "eha.p_a"));
    let volume = 2.9e-5 + AREA * (0.05 + last(&r, "eha.x")) + 5e-6;
    let compression = volume / beta * (pa - p0);
    let error = delivered - displaced - compression;
    assert!(
        error.abs() < 2e-3 * displaced,
        "delivered {delivered}, displaced {displaced}, compression {compression}"
    );
}

#[test]
fn every_pid_set_of_tables_3_and_4_runs_the_step() {
    let sets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/eha/pid");
    for (load, prefix) in [("inertia.eham", "inertia-"), ("spring.eham", "spring-")] {
        let mut m = model(load);
        let mut count = 0;
        let mut files: Vec<PathBuf> = std::fs::read_dir(&sets)
            .unwrap_or_else(|e| panic!("{e}"))
            .flatten()
            .map(|e| e.path())
            .collect();
        files.sort();
        for file in files.iter().filter(|f| {
            f.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix))
        }) {
            m.reset();
            m.set_file(file).unwrap_or_else(|e| panic!("{}", e.render()));
            let r = m
                .simulate(&SimOptions::default())
                .unwrap_or_else(|e| panic!("{}: {}", file.display(), e.render()));
            assert_eq!(r.time.last().copied(), Some(0.5), "{} runs to 0.5 s", file.display());
            // The 5 mm step is reached (rise time is limited by the speed limit).
            let x = r.column("eha.x").unwrap_or_default();
            assert!(x.iter().any(|&v| v > 4.5e-3), "{} reaches the setpoint", file.display());
            count += 1;
        }
        assert_eq!(count, 4, "four PID sets for {load}");
    }
}
