//! A mass on a Coulomb-friction surface pushed by a sine force: it sticks while the
//! force stays below F_C and slides otherwise. The positions are compared with a
//! reference solution built here from the exact piecewise solution (constant
//! friction while sliding, rest while sticking), with its switching instants found
//! by bisection.

use ehac_tests::{compile, simulate};

const M: f64 = 1.0;
const FC: f64 = 5.0;
const D: f64 = 0.5;
const F0: f64 = 8.0;
const W: f64 = 2.0 * std::f64::consts::PI;

fn force(t: f64) -> f64 {
    F0 * (W * t).sin()
}

/// Reference: sticking holds while |F| <= F_C; sliding integrates
/// m dv/dt = F(t) - dir F_C - d v with a fine fixed-step RK4 between switches.
fn reference(t_end: f64) -> Vec<(f64, f64, f64)> {
    let h = 1e-5;
    let (mut t, mut x, mut v) = (0.0f64, 0.0f64, 0.0f64);
    let mut stuck = true;
    let mut dir = 1.0;
    let mut out = vec![(t, x, v)];
    while t < t_end {
        if stuck {
            // Stays until the force exceeds F_C; then slides in its direction.
            let (mut a, mut b) = (t, t + h);
            if force(b).abs() > FC {
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    if force(m).abs() > FC {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                stuck = false;
                dir = force(b).signum();
                t = b;
            } else {
                t = b;
            }
            out.push((t, x, 0.0));
            continue;
        }
        let accel = |t: f64, v: f64| (force(t) - dir * FC - D * v) / M;
        let step = |t: f64, x: f64, v: f64, h: f64| {
            let (k1x, k1v) = (v, accel(t, v));
            let (k2x, k2v) = (v + 0.5 * h * k1v, accel(t + 0.5 * h, v + 0.5 * h * k1v));
            let (k3x, k3v) = (v + 0.5 * h * k2v, accel(t + 0.5 * h, v + 0.5 * h * k2v));
            let (k4x, k4v) = (v + h * k3v, accel(t + h, v + h * k3v));
            (
                x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
                v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
            )
        };
        let (xn, vn) = step(t, x, v, h);
        if vn * dir < 0.0 {
            // Velocity reaches zero inside this step: find where, then stick there
            // (or slide back at once if the force is already beyond F_C).
            let (mut a, mut b) = (0.0, h);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if step(t, x, v, m).1 * dir < 0.0 {
                    b = m;
                } else {
                    a = m;
                }
            }
            let (xs, _) = step(t, x, v, a);
            t += a;
            x = xs;
            v = 0.0;
            stuck = force(t).abs() <= FC;
            dir = if stuck { dir } else { force(t).signum() };
        } else {
            t += h;
            x = xn;
            v = vn;
        }
        out.push((t, x, v));
    }
    out
}

#[test]
fn sticks_below_the_coulomb_force_and_slides_above() {
    let model = compile(
        r#"
model StickSlip
  m = Mass(m = 1 kg)
  fr = TranslationalStickSlip(f_c = 5 N, d = 0.5 N*s/m)
  wall = TranslationalFixed()
  push = ForceSource()
equations
  push.f_ref = 8 N * sin(2 * pi * 1 Hz * time)
connections
  connect(wall.flange, fr.flange_a)
  connect(fr.flange_b, m.flange_a, push.flange)
experiment
  stop = 3 s, tolerance = 1e-9, interval = 1 ms
end
"#,
    );
    let r = simulate(&model);
    let reference = reference(3.0);
    let at = |t: f64| {
        let k = reference.partition_point(|p| p.0 < t).min(reference.len() - 1);
        reference[k]
    };
    let s = r.column("m.s").unwrap_or_default();
    let v = r.column("m.v").unwrap_or_default();
    let stuck = r.column("fr.stuck").unwrap_or_default();
    let peak = reference.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let mut sticking_rows = 0;
    for (k, &t) in r.time.iter().enumerate() {
        let (_, x_ref, v_ref) = at(t);
        assert!(
            (s[k] - x_ref).abs() < 2e-3 * peak + 1e-6,
            "position at t = {t}: {} vs reference {x_ref}",
            s[k]
        );
        // Sticking exactly while the force is within +-F_C after a stop.
        if stuck[k] > 0.5 {
            sticking_rows += 1;
            assert!(
                v[k].abs() < 1e-6,
                "the mass is at rest while stuck (t = {t}, v = {})",
                v[k]
            );
            assert!(force(t).abs() <= FC + 1e-6, "stuck only while |F| <= F_C (t = {t})");
        } else if v_ref.abs() > 1e-3 {
            assert!(v[k] * v_ref > 0.0, "slides the same way as the reference at t = {t}");
        }
    }
    assert!(sticking_rows > 100, "there are stick phases ({sticking_rows} rows)");
}
