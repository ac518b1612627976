//! The analytic sparse Jacobian of every test model agrees with finite differences
//! of the residual, at points away from the start (so every term is exercised).

use ehac_compiler::tape::Inputs;
use ehac_tests::compile;

/// What a tape reads at time `t`: `pre` as `d`, and `cj` 0.
fn inputs<'a>(t: f64, y: &'a [f64], yp: &'a [f64], p: &'a [f64], relations: &'a [bool], d: &'a [f64]) -> Inputs<'a> {
    Inputs {
        t,
        y,
        yp,
        p,
        relations,
        d,
        pre: d,
        cj: 0.0,
    }
}

/// Compares `dF/dy` and `dF/dy'` from the Jacobian tape with central differences
/// of the residual tape at a pseudo-random point.
fn check(text: &str) {
    let model = compile(text);
    let c = model.compiled();
    let n = c.size();
    let p = c.tape_parameters(&model.parameter_values());
    let relations = vec![false; c.relations.len()];
    let d = vec![0.0; c.discrete.len()];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let y: Vec<f64> = (0..n).map(|_| next()).collect();
    let yp: Vec<f64> = (0..n).map(|_| next()).collect();
    let t = 0.0123;
    let residual = |y: &[f64], yp: &[f64]| {
        let inp = inputs(t, y, yp, &p, &relations, &d);
        let mut regs = c.residual.scratch();
        let mut out = vec![0.0; n];
        c.residual.eval(&inp, &mut regs, &mut out);
        out
    };
    let inp = inputs(t, &y, &yp, &p, &relations, &d);
    let cj = 0.37;
    let mut regs = c.jacobian.scratch();
    let mut matrix = vec![0.0; c.jac_entries.len()];
    c.jacobian.eval(&Inputs { cj, ..inp }, &mut regs, &mut matrix);
    let value = |o: Option<u32>| o.map_or(0.0, |k| regs[k as usize]);
    let mut analytic_y = vec![vec![0.0; n]; n];
    let mut analytic_yp = vec![vec![0.0; n]; n];
    for (e, &entry) in c.jac_entries.iter().zip(&matrix) {
        analytic_y[e.row as usize][e.col as usize] = value(e.dy);
        analytic_yp[e.row as usize][e.col as usize] = value(e.dyp);
        // IDA's matrix entry is formed from the same registers, bit for bit (a
        // missing part is no term, not a zero one: the sign of a zero stays).
        let expected = match (e.dy, e.dyp) {
            (Some(_), None) => value(e.dy),
            (None, Some(_)) => cj * value(e.dyp),
            _ => value(e.dy) + cj * value(e.dyp),
        };
        assert_eq!(entry.to_bits(), expected.to_bits());
    }
    let h = 1e-6;
    for j in 0..n {
        for (which, analytic) in [(0, &analytic_y), (1, &analytic_yp)] {
            let (mut ya, mut yb, mut ypa, mut ypb) = (y.clone(), y.clone(), yp.clone(), yp.clone());
            if which == 0 {
                ya[j] += h;
                yb[j] -= h;
            } else {
                ypa[j] += h;
                ypb[j] -= h;
            }
            let (fa, fb) = (residual(&ya, &ypa), residual(&yb, &ypb));
            for i in 0..n {
                let fd = (fa[i] - fb[i]) / (2.0 * h);
                let an = analytic[i][j];
                let scale = 1.0 + fd.abs().max(an.abs());
                assert!(
                    (fd - an).abs() <= 1e-5 * scale,
                    "d residual {i} / d {}{} = {an} analytic, {fd} by differences\nresidual {i}: 0 = {}",
                    if which == 0 { "" } else { "der " },
                    c.column_names[j],
                    c.report.equations[i]
                );
            }
        }
    }
}

#[test]
fn rigid_masses_with_friction() {
    check(
        r#"
model TwoMassFriction
  m1 = Mass(m = 4.19 kg, s.start = 0.05 m, v.start = 0 m/s)
  m2 = Mass(m = 11.83 kg)
  fr = TranslationalFriction(f_c = 150 N, f_s = 150 N, d = 200 N*s/m, v_th = 0.3 m/s)
  fixed = TranslationalFixed()
  src = ForceSource()
equations
  src.f_ref = 1000 N * sin(2 * pi * 20 Hz * time)
connections
  connect(src.flange, m1.flange_a, fr.flange_b)
  connect(fr.flange_a, fixed.flange)
  connect(m1.flange_b, m2.flange_a)
end
"#,
    );
}

#[test]
fn nonlinear_functions_and_tables() {
    check(
        r#"
model Functions
  table t([1], [1]) -> [1] = akima [0, 0, 1, 2; 0, 1, 2, 3; 1, 2, 4, 1; 2, 0, 1, 5]
  variable x: Real(start = 0.1)
  variable y: Real
  variable z: Real
equations
  der(x) * 1 s = -sin(x) * y + exp(-x^2) * atan2(y, 1 + z^2)
  y = sqrt(1 + x^2) + t(x, z) - tanh(z) / (2 + cos(x))
  z = abs(x - y) + max(x, y) + log(2 + x^2) * x^3
end
"#,
    );
}

#[test]
fn an_rc_ladder_matrix_reads_one_slot_per_conductance() {
    // F1 = C1 v1' - (V - v1) / R1 + (v1 - v2) / R2, F2 = C2 v2' - (v1 - v2) / R2:
    // the matrix holds 1/R1 + 1/R2 + cj C1, -1/R2 twice and 1/R2 + cj C2 (up to
    // each row's sign). It forms them from the conductances the residual reads, so
    // it reads no slot of its own, and follows a parameter change.
    let mut model = compile(
        r#"
model Ladder
  source = ConstantVoltage(V = 1 V)
  r1 = Resistor(R = 1 kOhm)
  c1 = Capacitor(C = 1 uF, v.start = 0 V)
  r2 = Resistor(R = 2 kOhm)
  c2 = Capacitor(C = 3 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r1.p)
  connect(r1.n, c1.p, r2.p)
  connect(r2.n, c2.p)
  connect(c1.n, c2.n, source.n, gnd.p)
end
"#,
    );
    let c = model.compiled();
    let slots = |tape: &ehac_compiler::tape::Tape| -> std::collections::BTreeSet<u32> {
        let lifted = c.params.len() as u32;
        tape.ops
            .iter()
            .filter_map(|op| match *op {
                ehac_compiler::tape::Op::P(k) if k >= lifted => Some(k),
                _ => None,
            })
            .collect()
    };
    let (in_matrix, in_residual) = (slots(&c.jacobian), slots(&c.residual));
    assert_eq!(in_matrix.len(), 2, "one conductance per resistor: {in_matrix:?}");
    assert!(
        in_matrix.is_subset(&in_residual),
        "{in_matrix:?} not all in {in_residual:?}"
    );
    let column = |name: &str| c.column_names.iter().position(|n| n == name).expect(name);
    let (v1, v2) = (column("c1.v"), column("c2.v"));
    let cj = 2.5e3;
    for r2 in [2e3, 5e3] {
        model.set("r2.R", r2).expect("r2.R is a parameter");
        let c = model.compiled();
        let p = c.tape_parameters(&model.parameter_values());
        let (y, yp) = (vec![0.3; c.size()], vec![-0.7; c.size()]);
        let (relations, d) = (vec![false; c.relations.len()], vec![0.0; c.discrete.len()]);
        let inp = Inputs {
            cj,
            ..inputs(0.5, &y, &yp, &p, &relations, &d)
        };
        let mut matrix = vec![0.0; c.jac_entries.len()];
        c.jacobian.eval(&inp, &mut c.jacobian.scratch(), &mut matrix);
        // The row holding a capacitor's `cj C` term.
        let row_of = |col: usize| {
            c.jac_entries
                .iter()
                .find(|e| e.col as usize == col && e.dyp.is_some())
                .map(|e| e.row as usize)
                .expect("a diagonal entry")
        };
        let entry = |row: usize, col: usize| {
            c.jac_entries
                .iter()
                .zip(&matrix)
                .find(|(e, _)| (e.row as usize, e.col as usize) == (row, col))
                .map_or(0.0, |(_, &m)| m.abs())
        };
        let (f1, f2) = (row_of(v1), row_of(v2));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(close(entry(f1, v1), 1.0 / 1e3 + 1.0 / r2 + cj * 1e-6));
        assert!(close(entry(f1, v2), 1.0 / r2));
        assert!(close(entry(f2, v1), 1.0 / r2));
        assert!(close(entry(f2, v2), 1.0 / r2 + cj * 3e-6));
    }
}
