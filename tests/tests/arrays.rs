//! Arrays and `for` loops against the same models written out, analytical
//! solutions and a transmission line's physics; array parameters set by element;
//! structural parameters given at compile time.

use std::path::Path;

use ehac::{CompileOptions, Model, SimOptions};
use ehac_tests::{compile, simulate, simulate_with};

fn example(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn compile_file_with(path: &str, structural: &[(&str, f64)]) -> Model {
    let options = CompileOptions {
        structural: structural.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
        ..CompileOptions::default()
    };
    match Model::compile_file(&example(path), &options) {
        Ok(m) => m,
        Err(e) => panic!("{path} did not compile:\n{}", e.render()),
    }
}

/// The N-mass chain written out by hand, element by element, as the chain
/// benchmark writes it: no arrays, no loops.
fn chain_written_out(n: usize) -> String {
    let mut s = String::from("model ChainByHand\n  wall = TranslationalFixed()\n");
    for k in 1..=n {
        s += &format!("  m{k} = Mass(m = 1 kg)\n  sd{k} = TranslationalSpringDamper(c = 1e4 N/m, d = 10 N*s/m)\n");
    }
    s += "  source = Sine(amplitude = 1, f = 5 Hz)\n  force = ForceSource()\nconnections\n";
    s += "  connect(wall.flange, sd1.flange_a)\n";
    for k in 1..=n {
        s += &format!("  connect(sd{k}.flange_b, m{k}.flange_a)\n");
        if k < n {
            s += &format!("  connect(m{k}.flange_b, sd{}.flange_a)\n", k + 1);
        }
    }
    s += &format!("  connect(m{n}.flange_b, force.flange)\n  connect(source.y, force.f_ref)\n");
    s += "experiment\n  stop = 1 s, tolerance = 1e-6, interval = 1 ms\nend\n";
    s
}

#[test]
fn the_chain_example_with_n_10_moves_as_the_chain_written_out() {
    let looped = compile_file_with("examples/scaling/chain.eham", &[("N", 10.0)]);
    let by_hand = compile(&chain_written_out(10));
    assert_eq!(looped.compiled().report.states.len(), 20, "two states per mass");
    let a = simulate(&looped);
    let b = simulate(&by_hand);
    assert_eq!(a.time.len(), 1001, "1 s every 1 ms");
    let x_end = a.column("x_end").expect("x_end");
    assert_eq!(x_end, a.column("m[10].s").expect("elements are named m[k]"));
    let reference = b.column("m10.s").expect("m10.s");
    let amplitude = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // A 1 N force at 5 Hz on a stiff chain: a few tenths of a millimetre.
    assert!(amplitude > 1e-5 && amplitude < 1e-2, "amplitude {amplitude}");
    let worst = x_end
        .iter()
        .zip(&reference)
        .map(|(x, r)| (x - r).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3 * amplitude, "deviation {worst} of {amplitude}");
}

const DECAYS: &str = r#"
model Decays "x[i] decays from i with time constant tau[i]"
  structural parameter N: Integer = 5
  parameter tau[N]: Time = {1 s, 2 s, 3 s, 4 s, 5 s}
  parameter gain: Real = 3
  variable x[N]: Real(start = {1, 2, 3, 4, 5}, fixed = true)
  variable y[N]: Real
  variable total: Real
  variable weighted: Real
  variable biggest: Real
  variable smallest: Real
  variable tail: Real
equations
  for i in 1:N
    tau[i] * der(x[i]) = -x[i]
  end
  y = gain * x - x[1] + x[1]
  total = sum(x)
  weighted = sum(i * x[i] for i in 1:N)
  biggest = max(x)
  smallest = min(x[2:N])
  tail = product(x[N - 1:N])
experiment
  stop = 1 s, interval = 0.1 s, tolerance = 1e-9
end
"#;

#[test]
fn array_equations_and_reductions_follow_the_exponentials() {
    let model = compile(DECAYS);
    let r = simulate(&model);
    let x = |i: usize, t: f64| i as f64 * (-t / i as f64).exp();
    let t = 1.0;
    let close = |name: &str, want: f64| {
        let got = r.final_value(name).unwrap_or_else(|| panic!("no {name}"));
        assert!(
            (got - want).abs() < 1e-6 * want.abs().max(1.0),
            "{name}: {got}, want {want}"
        );
    };
    for i in 1..=5 {
        close(&format!("x[{i}]"), x(i, t));
        close(&format!("y[{i}]"), 3.0 * x(i, t));
    }
    close("total", (1..=5).map(|i| x(i, t)).sum());
    close("weighted", (1..=5).map(|i| i as f64 * x(i, t)).sum());
    close("biggest", x(5, t));
    close("smallest", x(2, t));
    close("tail", x(4, t) * x(5, t));
}

#[test]
fn array_parameters_are_set_by_element_at_run_time() {
    let mut model = compile(DECAYS);
    model.set("tau[2]", 4.0).expect("tau[2] is a parameter");
    let r = simulate(&model);
    let got = r.final_value("x[2]").expect("x[2]");
    assert!((got - 2.0 * (-0.25f64).exp()).abs() < 1e-6, "x[2] = {got}");
    let err = model.set("tau[6]", 1.0).expect_err("there are five");
    assert!(err.codes().contains(&"E0602"), "{}", err.render());
}

#[test]
fn a_structural_size_is_refused_by_set_and_taken_by_a_new_compile() {
    let mut model = compile(DECAYS);
    let err = model.set("N", 3.0).expect_err("structural");
    assert!(err.codes().contains(&"E0603"), "{}", err.render());
    let three = DECAYS
        .replace("= {1 s, 2 s, 3 s, 4 s, 5 s}", "= 2 s")
        .replace("start = {1, 2, 3, 4, 5}", "start = 1");
    let options = CompileOptions {
        structural: vec![("N".into(), 3.0)],
        ..CompileOptions::default()
    };
    let small = Model::compile_str("decays.eham", &three, &options).expect("compiles with N = 3");
    assert_eq!(small.compiled().report.states.len(), 3);
    let r = simulate(&small);
    let total = r.final_value("total").expect("total");
    assert!((total - 3.0 * (-0.5f64).exp()).abs() < 1e-6, "total {total}");
    assert!(r.column("x[4]").is_none(), "three elements only");
    let options = CompileOptions {
        structural: vec![("gain".into(), 3.0)],
        ..CompileOptions::default()
    };
    let err = Model::compile_str("decays.eham", &three, &options)
        .err()
        .expect("gain is not structural");
    assert!(err.codes().contains(&"E0602"), "{}", err.render());
}

/// The step reaches the load after N sqrt(L C) and settles at the DC divider value.
#[test]
fn the_transmission_line_delays_the_step_by_n_segment_times() {
    let model = compile_file_with("examples/transmission_line.eham", &[]);
    let r = simulate_with(&model, &SimOptions::default());
    let v = r.column("v_out").expect("v_out");
    let (n, l, c, seg_r) = (50.0, 250e-9, 100e-12, 1e-3);
    let delay = n * f64::sqrt(l * c);
    let dc = 50.0 / (50.0 + n * seg_r + 50.0);
    let crossing = r
        .time
        .iter()
        .zip(&v)
        .find(|(_, &v)| v > dc / 2.0)
        .map(|(&t, _)| t)
        .expect("the step arrives");
    assert!(
        (crossing - delay).abs() < 0.1 * delay,
        "half value at {crossing}, delay {delay}"
    );
    let early = r.value_at("v_out", 0.7 * delay).expect("v_out");
    assert!(early.abs() < 1e-3 * dc, "nothing arrives before the delay: {early}");
    let late: Vec<f64> = r
        .time
        .iter()
        .zip(&v)
        .filter(|(&t, _)| t > 2.4 * delay)
        .map(|(_, &v)| v)
        .collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    assert!((mean - dc).abs() < 1e-2 * dc, "settles at {mean}, DC {dc}");
    assert_eq!(
        model.compiled().report.states.len(),
        100,
        "an inductor and a capacitor per segment"
    );
}

/// A `when` inside a loop is one `when` per value: clock `i` ticks every
/// `i * 0.1 s` from 0, so by 0.95 s counter `i` has counted 1 + floor(9.5 / i) ticks.
#[test]
fn a_when_in_a_loop_is_one_clock_per_element() {
    let model = compile(
        r#"
model Clocks
  structural parameter N: Integer = 5
  discrete variable c[N]: Real(start = 0)
  variable x: Real(start = 1)
equations
  der(x) = -x / 1 s
  for i in 1:N
    when sample(0 s, i * 0.1 s) then
      c[i] = pre(c[i]) + 1
    end
  end
experiment
  stop = 0.95 s, interval = 0.05 s
end
"#,
    );
    let r = simulate(&model);
    for i in 1..=5usize {
        let want = 1.0 + (9.5 / i as f64).floor();
        assert_eq!(r.final_value(&format!("c[{i}]")), Some(want), "clock {i}");
    }
}

/// Arrays of nodes and parameters with units, connected in a loop: a divider of
/// resistors R[k] in series from 1 V to ground, each node at the share of the
/// resistance below it.
#[test]
fn a_node_array_divides_the_voltage() {
    let mut model = compile(
        r#"
component Divider "resistors r[k] in series from p[1] to p[N + 1]"
  structural parameter N: Integer = 4
  parameter R[N]: Resistance = {1 Ohm, 2 Ohm, 3 Ohm, 4 Ohm}
  node p[N + 1]: Electrical
  r[N] = Resistor(R = R) "r[k] takes R[k]"
connections
  for k in 1:N
    connect(p[k], r[k].p)
    connect(r[k].n, p[k + 1])
  end
end

model Ladder
  d = Divider()
  source = ConstantVoltage(V = 1 V)
  gnd = Ground()
  variable v[5]: Voltage
equations
  for k in 1:5
    v[k] = d.p[k].v
  end
connections
  connect(source.p, d.p[1])
  connect(source.n, d.p[5], gnd.p)
experiment
  stop = 1 s, interval = 0.5 s
end
"#,
    );
    let check = |model: &Model, r: [f64; 4]| {
        let result = simulate(model);
        let total: f64 = r.iter().sum();
        for k in 1..=5 {
            let below: f64 = r[k - 1..].iter().sum();
            let got = result.final_value(&format!("v[{k}]")).expect("v[k]");
            assert!(
                (got - below / total).abs() < 1e-9,
                "v[{k}] = {got}, want {}",
                below / total
            );
        }
    };
    check(&model, [1.0, 2.0, 3.0, 4.0]);
    model.set("d.R[3]", 13.0).expect("an element of an array parameter");
    check(&model, [1.0, 2.0, 13.0, 4.0]);
}
