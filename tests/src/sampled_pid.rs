//! The 2 kHz discrete PID on a first-order plant, and the recursion it must follow
//! (shared by the IDA and the ODE-solver tests).

use ehac::SimResult;

pub const PID: &str = r#"
model SampledPID "a discrete PID at 2 kHz on the first-order plant T dx/dt = -x + u"
  parameter T: Time = 5 ms
  pid = DiscretePID(Ts = 0.5 ms, Kp = 2, Ki = 300, Kd = 0.001, N = 500, uMax = 3, uMin = -3)
  ref = Constant1(value = 1)
  variable x: Real(start = 0)
equations
  T * der(x) = -x + pid.u
  pid.y = x
connections
  connect(ref.y, pid.r)
experiment
  stop = 20 ms, tolerance = 1e-10, interval = 0.5 ms
end

component Constant1 "a constant signal"
  parameter value: Real = 1
  output y: Real
equations
  y = value
end
"#;

/// The PID's output and the plant at each sample against the recursion computed
/// by hand (the plant solved exactly while `u` is held).
pub fn check_pid(result: &SimResult, what: &str, bound: f64) {
    let (ts, t_plant): (f64, f64) = (0.5e-3, 5e-3);
    let (kp, ki, kd, n, umax) = (2.0, 300.0, 1e-3, 500.0, 3.0);
    let a = (-ts / t_plant).exp();
    let (mut x, mut e_prev, mut i, mut d, mut unlimited_prev) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let u_sim = result.column("pid.u").unwrap_or_default();
    let x_sim = result.column("x").unwrap_or_default();
    for k in 0..40 {
        let t = k as f64 * ts;
        let e = 1.0 - x;
        d = (d + kd * n * (e - e_prev)) / (1.0 + n * ts);
        if !((unlimited_prev > umax && e > 0.0) || (unlimited_prev < -umax && e < 0.0)) {
            i += ki * ts * e;
        }
        let unlimited = kp * e + i + d;
        let u = unlimited.clamp(-umax, umax);
        let row = result
            .time
            .iter()
            .rposition(|&rt| (rt - t).abs() < 1e-12)
            .expect("a row at each sample");
        assert!(
            (u_sim[row] - u).abs() < bound,
            "{what}: u at t = {t}: {} against {u}",
            u_sim[row]
        );
        assert!(
            (x_sim[row] - x).abs() < bound,
            "{what}: x at t = {t}: {} against {x}",
            x_sim[row]
        );
        x = u + (x - u) * a;
        e_prev = e;
        unlimited_prev = unlimited;
    }
}
