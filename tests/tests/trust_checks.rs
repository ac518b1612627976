//! Models that are not what they seem are refused at compile time, and valid
//! models that look alike are not: a circuit with no reference potential, a
//! fixed start value the equations contradict, a signal connection across
//! units; and a large erroneous file reports its errors in linear time.

use ehac::{CompileOptions, Model};
use ehac_tests::{compile, compile_error, simulate};

const RC: &str = "model RC
  source = ConstantVoltage(V = 5 V)
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 5 ms, interval = 1 ms, tolerance = 1e-8
end
";

#[test]
fn a_circuit_without_ground_is_refused_naming_its_nodes() {
    let floating = RC.replace("  gnd = Ground()\n", "").replace(", gnd.p)", ")");
    let e = compile_error(&floating);
    assert_eq!(e.codes(), ["E0232"]);
    let text = e.render();
    assert!(text.contains("source.p, source.n, r.p, r.n, c.p, c.n"), "{text}");
}

#[test]
fn a_grounded_circuit_charges_as_the_analytical_solution() {
    let r = simulate(&compile(RC));
    let v = r.final_value("c.v").unwrap_or_default();
    let exact = 5.0 * (1.0 - (-5.0f64).exp());
    assert!((v - exact).abs() < 1e-5, "c.v(5 ms) = {v}, expected {exact}");
}

#[test]
fn a_reference_through_a_large_resistor_counts() {
    // 1 TOhm to ground fixes the level, however weakly: not a floating circuit.
    let weak = RC
        .replace(
            "  gnd = Ground()\n",
            "  gnd = Ground()\n  leak = Resistor(R = 1e12 Ohm)\n",
        )
        .replace(
            "connect(c.n, source.n, gnd.p)",
            "connect(c.n, source.n, leak.p)\n  connect(leak.n, gnd.p)",
        );
    let r = simulate(&compile(&weak));
    let v = r.final_value("c.v").unwrap_or_default();
    assert!((v - 5.0 * (1.0 - (-5.0f64).exp())).abs() < 1e-4, "c.v = {v}");
}

#[test]
fn only_the_floating_one_of_two_circuits_is_named() {
    let two = RC.replace(
        "connections\n",
        "  s2 = ConstantVoltage(V = 1 V)\n  r2 = Resistor(R = 1 kOhm)\nconnections\n  connect(s2.p, r2.p)\n  connect(r2.n, s2.n)\n",
    );
    let text = compile_error(&two).render();
    assert!(text.contains("nodes: s2.p, s2.n, r2.p, r2.n\n"), "{text}");
}

#[test]
fn a_free_mass_has_its_position_as_a_state_and_is_not_floating() {
    // No fixed flange: the position's start value is the reference.
    let m = compile(
        "model Free
  mass = Mass(m = 2 kg, s.start = 1 m, v.start = 0 m/s)
  push = ConstantForce(f = 4 N)
connections
  connect(push.flange, mass.flange_a)
experiment
  stop = 1 s, interval = 0.5 s, tolerance = 1e-8
end
",
    );
    // s = s0 + a t^2 / 2 with a = f / m = 2 m/s^2.
    let s = simulate(&m).final_value("mass.s").unwrap_or_default();
    assert!((s - 2.0).abs() < 1e-6, "mass.s(1 s) = {s}");
}

#[test]
fn a_fixed_start_on_an_algebraic_variable_is_over_determined() {
    let e = compile_error(
        "model Over
  variable x: Real(start = 1)
  variable y: Real(start = 5, fixed = true)
equations
  der(x) = -x / 1 s
  y = 2*x
end
",
    );
    assert_eq!(e.codes(), ["E0608"]);
    let text = e.render();
    assert!(text.contains("`y`") && text.contains("y = 2*x"), "{text}");
}

#[test]
fn a_fixed_start_on_a_state_is_kept() {
    let m = compile(
        "model Fixed
  variable x: Real(start = 3, fixed = true)
equations
  der(x) = -x / 1 s
experiment
  stop = 1 s, interval = 0.5 s, tolerance = 1e-10
end
",
    );
    let x = simulate(&m).final_value("x").unwrap_or_default();
    assert!((x - 3.0 * (-1.0f64).exp()).abs() < 1e-7, "x(1 s) = {x}");
}

const DRIVE: &str = "model Drive
  vs = ConstantVoltage(V = 2 V)
  vsen = VoltageSensor()
  gnd = Ground()
  ts = TorqueSource()
  j = Inertia(J = 1 kg*m^2)
SIGNAL
connections
  connect(vs.p, vsen.p)
  connect(vs.n, vsen.n, gnd.p)
  connect(ts.flange, j.flange_a)
  CONNECT
experiment
  stop = 1 s, interval = 0.5 s, tolerance = 1e-8
end
";

#[test]
fn volts_into_a_torque_input_are_refused_with_both_ends() {
    let text = compile_error(
        &DRIVE
            .replace("SIGNAL\n", "")
            .replace("CONNECT", "connect(vsen.v, ts.tau_ref)"),
    )
    .render();
    assert!(
        text.contains("error[E0231]") && text.contains("in V") && text.contains("in J"),
        "{text}"
    );
}

#[test]
fn a_plain_signal_carries_any_quantity_into_a_torque_input() {
    // A gain block's output is a plain `Real`: its value is the torque in SI.
    let m = compile(
        &DRIVE
            .replace("SIGNAL", "  k = Gain(k = 1.5)")
            .replace("CONNECT", "connect(vsen.v, k.u)\n  connect(k.y, ts.tau_ref)"),
    );
    // Torque 3 N m on 1 kg m^2 from rest: w(1 s) = 3 rad/s.
    let w = simulate(&m).final_value("j.w").unwrap_or_default();
    assert!((w - 3.0).abs() < 1e-6, "j.w(1 s) = {w}");
}

#[test]
fn ten_names_of_a_million_characters_give_ten_errors() {
    // Each unknown component name was compared with every library name by a full
    // edit distance: 10^8 steps a pair, minutes for the file.
    let mut text = String::from("model M\n");
    for k in 0..10u8 {
        let name: String = (0..1_000_000)
            .map(|i| char::from(b'a' + ((i * 7 + usize::from(k)) % 26) as u8))
            .collect();
        text += &format!("  x{k} = {name}()\n");
    }
    text += "end\n";
    let e = Model::compile_str("long.eham", &text, &CompileOptions::default())
        .err()
        .expect("unknown components");
    assert_eq!(e.codes(), ["E0202"; 10]);
}

#[test]
fn a_table_file_with_a_byte_order_mark_reads_its_first_row() {
    // Spreadsheets write a BOM first; it once made the first row a header.
    let dir = std::env::temp_dir().join(format!("ehac-bom-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary directory");
    std::fs::write(dir.join("t.csv"), "\u{feff}0, 10\n1, 30\n").expect("table");
    let model = "model T
  table f([1]) -> [1] = linear file(\"t.csv\")
  variable y: Real
equations
  y = f(time / 1 s)
experiment
  stop = 0.5 s, interval = 0.25 s
end
";
    std::fs::write(dir.join("t.eham"), model).expect("model");
    let m = Model::compile_file(&dir.join("t.eham"), &CompileOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let r = simulate(&m);
    let _ = std::fs::remove_dir_all(&dir);
    // Between (0, 10) and (1, 30): y(0.5) = 20; without the first row it would be 30.
    let y = r.final_value("y").unwrap_or_default();
    assert!((y - 20.0).abs() < 1e-9, "y(0.5 s) = {y}");
}
