//! Packages, imports and conditional parts: a user's own `Resistor` beside the
//! library's, a package of the user's own parts used through `import`, and a damper
//! that a structural flag removes, each against its analytical response.

use std::path::{Path, PathBuf};

use ehac::{CompileOptions, Model};
use ehac_tests::{compile, compile_error, max_error, simulate};

/// A project directory: the model file and its `lib/` of extra files.
fn project(name: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ehac-packages-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for (path, text) in files {
        let full = dir.join(path);
        std::fs::create_dir_all(full.parent().expect("a directory")).expect("temporary directory");
        std::fs::write(&full, text).expect("temporary file");
    }
    dir
}

fn compile_in(dir: &Path, model: &str) -> Result<Model, ehac::Error> {
    Model::compile_file(&dir.join(model), &CompileOptions::default())
}

/// The user's resistor, a temperature-dependent one, has the library's name.
const USER_RESISTOR: &str = r#"
component Resistor "the user's own resistor: R_T = R0 (1 + alpha (T - T0))"
  node p, n: Electrical
  parameter R0: Resistance = 1 kOhm
  parameter alpha: [1/K] = 4e-3 1/K
  parameter dT: [K] = 50 K "temperature above the reference"
  variable R_T: Resistance
  variable v: Voltage
  variable i: Current
equations
  R_T = R0 * (1 + alpha * dT)
  v = p.v - n.v
  v = R_T * i
  p.i = i
  n.i = -i
end
"#;

/// A package of the user's own parts, on the library's parts.
const DIVIDER: &str = r#"
import Electrical.*

component Divider "two resistors in series with a tap between them"
  node p, n, tap: Electrical
  parameter R1: Resistance = 1 kOhm
  parameter R2: Resistance = 3 kOhm
  upper = Resistor(R = R1)
  lower = Resistor(R = R2)
connections
  connect(p, upper.p)
  connect(upper.n, lower.p, tap)
  connect(lower.n, n)
end
"#;

const SYSTEM: &str = r#"
import MyParts.Divider

model System "an RC charge through the user's resistor, a divider and a DC motor"
  source = ConstantVoltage(V = 1 V)
  r = Resistor()
  c = Capacitor(C = 1 uF, v.start = 0 V)
  divider = Divider()
  load = Electrical.Resistor(R = 1 MOhm)
  motor = Electrical.DCMotor(R = 1 Ohm, L = 1 mH, k = 0.1 N*m/A, J = 1e-4 kg*m^2)
  gnd = Ground()
connections
  connect(source.p, r.p, divider.p, motor.p)
  connect(r.n, c.p)
  connect(divider.tap, load.p)
  connect(source.n, c.n, divider.n, load.n, motor.n, gnd.p)
experiment
  stop = 10 ms, tolerance = 1e-10, interval = 0.1 ms
end
"#;

#[test]
fn a_users_resistor_beside_the_librarys_and_a_users_package() {
    let dir = project(
        "system",
        &[
            ("system.eham", SYSTEM),
            ("lib/Resistor.eham", USER_RESISTOR),
            ("lib/MyParts/divider.eham", DIVIDER),
        ],
    );
    let model = compile_in(&dir, "system.eham").unwrap_or_else(|e| panic!("{}", e.render()));
    let result = simulate(&model);
    // The model's `Resistor` is the user's: R = 1 kOhm (1 + 4e-3 * 50) = 1.2 kOhm.
    let tau = 1.2e3 * 1e-6;
    let (err, at) = max_error(&result, "c.v", 1.0, |t| 1.0 - (-t / tau).exp());
    assert!(
        err < 1e-6,
        "RC charge through the user's resistor off by {err:e} at t = {at}"
    );
    assert_eq!(result.final_value("r.R_T"), Some(1.2e3));
    // Inside the library's motor and the user's package, `Resistor` is the library's.
    for name in ["motor.r.R_T", "divider.upper.R_T", "divider.lower.R_T"] {
        assert!(result.column(name).is_none(), "`{name}`: the user's resistor leaked in");
    }
    // The divider's tap under a 1 MOhm load: 1 V * (3k || 1M) / (1k + 3k || 1M).
    let lower = 1.0 / (1.0 / 3e3 + 1.0 / 1e6);
    let tap = lower / (1e3 + lower);
    let v = result.final_value("load.v").expect("load.v");
    assert!((v - tap).abs() < 1e-12, "tap voltage {v}, expected {tap}");
    // The motor runs up towards its no-load speed V / k = 10 rad/s.
    let w = result.final_value("motor.w").expect("motor.w");
    assert!(w > 0.0 && w < 10.0, "motor speed {w}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn two_wildcard_imports_offering_one_name_are_an_error_naming_both() {
    let part = |law: &str| format!("component Part \"a part\"\n  variable x: Real\nequations\n  {law}\nend\n");
    let (a, b) = (part("x = 1"), part("x = 2"));
    let model = "import A.*\nimport B.*\n\nmodel M\n  p = Part()\nend\n";
    let dir = project(
        "ambiguous",
        &[("m.eham", model), ("lib/A/a.eham", &a), ("lib/B/b.eham", &b)],
    );
    let text = compile_in(&dir, "m.eham").err().expect("ambiguous").render();
    assert!(
        text.contains("E0252") && text.contains("`A`") && text.contains("`B`"),
        "{text}"
    );
    // Qualified, either is fine and is the one named.
    for (which, x) in [("A", 1.0), ("B", 2.0)] {
        let qualified = model.replace("Part()", &format!("{which}.Part()"));
        std::fs::write(dir.join("m.eham"), qualified).expect("write");
        let m = compile_in(&dir, "m.eham").unwrap_or_else(|e| panic!("{}", e.render()));
        assert_eq!(simulate(&m).final_value("p.x"), Some(x));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A mass on a spring to a wall, with a damper in parallel that `useDamper`
/// removes (underdamped decay with it, an undamped cosine without) or a
/// `redeclare` replaces.
const MSD: &str = r#"
component Suspension "spring and optional damper between two flanges"
  node flange_a, flange_b: Translational
  structural parameter useDamper: Boolean = true
  parameter c: TranslationalSpringConstant = 100 N/m
  spring = TranslationalSpring(c = c)
  replaceable damper = TranslationalDamper(d = 2 N*s/m) if useDamper
connections
  connect(flange_a, spring.flange_a, damper.flange_a)
  connect(spring.flange_b, damper.flange_b, flange_b)
end

model MSD
  structural parameter damped: Boolean = true
  mass = Mass(m = 1 kg, s.start = 0.1 m, v.start = 0 m/s)
  suspension = Suspension(useDamper = damped and true)
  fixed = TranslationalFixed()
connections
  connect(fixed.flange, suspension.flange_a)
  connect(suspension.flange_b, mass.flange_a)
experiment
  stop = 3 s, tolerance = 1e-10, interval = 1 ms
end
"#;

#[test]
fn a_conditional_damper_present_and_absent() {
    let (omega, x0) = (10.0_f64, 0.1);
    let damped = simulate(&compile(MSD));
    let zeta = 2.0 / (2.0 * 100.0_f64.sqrt());
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let decay =
        |t: f64| (-zeta * omega * t).exp() * x0 * ((omega_d * t).cos() + zeta * omega / omega_d * (omega_d * t).sin());
    let (err, at) = max_error(&damped, "mass.s", x0, decay);
    assert!(err < 1e-5, "damped response off by {err:e} at t = {at}");
    assert!(damped.column("suspension.damper.f").is_some());

    let free = simulate(&compile(
        &MSD.replace("damped: Boolean = true", "damped: Boolean = false"),
    ));
    let (err, at) = max_error(&free, "mass.s", x0, |t| x0 * (omega * t).cos());
    assert!(err < 1e-5, "undamped response off by {err:e} at t = {at}");
    assert!(
        free.column("suspension.damper.f").is_none(),
        "the absent damper has no variables"
    );
    // Energy is conserved without the damper: after three periods the amplitude is intact.
    let energy = |s: f64, v: f64| 0.5 * 100.0 * s * s + 0.5 * v * v;
    let (s, v) = (free.final_value("mass.s").unwrap(), free.final_value("mass.v").unwrap());
    assert!((energy(s, v) / energy(x0, 0.0) - 1.0).abs() < 1e-6);
}

#[test]
fn an_absent_part_read_by_an_equation_is_an_error() {
    let text = MSD
        .replace("damped: Boolean = true", "damped: Boolean = false")
        .replace(
            "connections\n  connect(fixed",
            "  variable f: Force\nequations\n  f = suspension.damper.f\nconnections\n  connect(fixed",
        )
        .replace("end\n\nmodel", "end\n\nmodel");
    let text = compile_error(&text).render();
    assert!(text.contains("E0262") && text.contains("absent"), "{text}");
}

#[test]
fn a_condition_reads_structural_booleans_only() {
    let plain = MSD.replace("structural parameter useDamper", "parameter useDamper");
    let text = compile_error(&plain).render();
    assert!(
        text.contains("E0261") && text.contains("not a structural parameter"),
        "{text}"
    );
    let number = MSD.replace("if useDamper", "if c");
    let text = compile_error(&number).render();
    assert!(text.contains("E0261"), "{text}");
    let count = MSD.replace("if useDamper", "if 2");
    let text = compile_error(&count).render();
    assert!(text.contains("E0260") && text.contains("Boolean"), "{text}");
}

/// `examples/packages/`: the user's package `MyParts` through `import`; its motor
/// settles at `V k / (k^2 + R d)` with the friction, at `V / k` without it.
#[test]
fn the_package_example_settles_at_its_steady_speed() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/packages/axis.eham");
    let text = std::fs::read_to_string(path).expect("the example");
    let (v, k, r, d) = (1.0_f64, 0.1_f64, 1.0_f64, 1e-3_f64);
    for (damped, speed) in [(true, v * k / (k * k + r * d)), (false, v / k)] {
        let text = text.replace("damped: Boolean = true", &format!("damped: Boolean = {damped}"));
        let model =
            Model::compile_str(path, &text, &CompileOptions::default()).unwrap_or_else(|e| panic!("{}", e.render()));
        let w = simulate(&model).final_value("axis.load.w").expect("axis.load.w");
        // Two seconds are 18 mechanical time constants: settled to 1e-7.
        assert!(
            (w / speed - 1.0).abs() < 1e-6,
            "damped = {damped}: {w} rad/s, expected {speed}"
        );
    }
}

#[test]
fn a_redeclared_part_is_built_from_the_replacement() {
    // A second spring of 300 N/m instead of the damper: undamped at sqrt(400) rad/s.
    let text = MSD.replace(
        "Suspension(useDamper = damped and true)",
        "Suspension(redeclare damper = TranslationalSpring(c = 300 N/m))",
    );
    let result = simulate(&compile(&text));
    let (err, at) = max_error(&result, "mass.s", 0.1, |t| 0.1 * (20.0 * t).cos());
    assert!(err < 1e-5, "two springs in parallel off by {err:e} at t = {at}");
    assert_eq!(
        result.final_value("suspension.damper.c"),
        None,
        "parameters are not outputs"
    );
    assert!(result.column("suspension.damper.f").is_some());
    // The declaration's `d = 2 N*s/m` went with the damper; an outer modifier
    // must name a parameter of the replacement.
    let outer = text.replace("c = 300 N/m))", "c = 300 N/m), damper.d = 1 N*s/m)");
    let text = compile_error(&outer).render();
    assert!(text.contains("E0203") && text.contains("`d`"), "{text}");
}

#[test]
fn a_replacement_needs_the_declared_nodes_and_a_replaceable_part() {
    let redeclare = |with: &str| {
        MSD.replace(
            "Suspension(useDamper = damped and true)",
            &format!("Suspension({with})"),
        )
    };
    let electrical = compile_error(&redeclare("redeclare damper = Resistor()")).render();
    assert!(
        electrical.contains("E0264") && electrical.contains("no `flange_a`"),
        "{electrical}"
    );
    let one_flange = compile_error(&redeclare("redeclare damper = TranslationalFixed()")).render();
    assert!(
        one_flange.contains("E0264") && one_flange.contains("flange_a"),
        "{one_flange}"
    );
    let fixed = compile_error(&redeclare("redeclare spring = TranslationalDamper()")).render();
    assert!(fixed.contains("E0263") && fixed.contains("not replaceable"), "{fixed}");
    let missing = compile_error(&redeclare("redeclare dampr = TranslationalDamper()")).render();
    assert!(
        missing.contains("E0263") && missing.contains("no part `dampr`"),
        "{missing}"
    );
    let unknown = compile_error(&redeclare("redeclare damper = Dampr()")).render();
    assert!(unknown.contains("E0202"), "{unknown}");
}
