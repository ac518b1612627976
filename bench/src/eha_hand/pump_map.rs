//! The pump torque map of the hand-written EHA: Akima along speed on every
//! pressure grid line, then Akima along pressure, extrapolated linearly (the
//! algorithm of ehac's `table` module, written without allocation).

use std::f64::consts::PI;

/// The grid, the torques and the node slopes along speed.
#[derive(Clone, Debug)]
pub(super) struct PumpMap {
    /// Speeds [rad/s], pressure rises [Pa], torques [N m] (`values[i * n2 + j]`).
    u1: Vec<f64>,
    u2: Vec<f64>,
    values: Vec<f64>,
    /// Akima node slopes along `u1` per grid line `j`: `slopes[j * n1 + i]`.
    slopes: Vec<f64>,
}

const MAX_GRID: usize = 32;

fn akima_slopes(x: &[f64], y: &[f64], out: &mut [f64]) {
    let n = x.len();
    let mut ext = [0.0; MAX_GRID + 3];
    for k in 0..n - 1 {
        ext[k + 2] = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    }
    if n == 2 {
        out[0] = ext[2];
        out[1] = ext[2];
        return;
    }
    ext[1] = 2.0 * ext[2] - ext[3];
    ext[0] = 2.0 * ext[1] - ext[2];
    ext[n + 1] = 2.0 * ext[n] - ext[n - 1];
    ext[n + 2] = 2.0 * ext[n + 1] - ext[n];
    for i in 0..n {
        let (m0, m1, m2, m3) = (ext[i], ext[i + 1], ext[i + 2], ext[i + 3]);
        let (w1, w2) = ((m3 - m2).abs(), (m1 - m0).abs());
        out[i] = if w1 + w2 == 0.0 {
            0.5 * (m1 + m2)
        } else {
            (w1 * m1 + w2 * m2) / (w1 + w2)
        };
    }
}

/// Value and derivative of the Hermite interpolant through `(x, y)` with node slopes `s`.
fn hermite(x: &[f64], y: &[f64], s: &[f64], xq: f64) -> (f64, f64) {
    let n = x.len();
    if xq <= x[0] {
        return (y[0] + s[0] * (xq - x[0]), s[0]);
    }
    if xq >= x[n - 1] {
        return (y[n - 1] + s[n - 1] * (xq - x[n - 1]), s[n - 1]);
    }
    let i = x.partition_point(|&v| v <= xq).saturating_sub(1).min(n - 2);
    let h = x[i + 1] - x[i];
    let t = (xq - x[i]) / h;
    let (s0, s1) = (s[i], s[i + 1]);
    let h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t);
    let h10 = t * (1.0 - t) * (1.0 - t);
    let h01 = t * t * (3.0 - 2.0 * t);
    let h11 = t * t * (t - 1.0);
    let value = h00 * y[i] + h10 * h * s0 + h01 * y[i + 1] + h11 * h * s1;
    let d00 = 6.0 * t * (t - 1.0) / h;
    let d10 = (1.0 - t) * (1.0 - 3.0 * t);
    let d11 = t * (3.0 * t - 2.0);
    (value, d00 * (y[i] - y[i + 1]) + d10 * s0 + d11 * s1)
}

impl PumpMap {
    pub(super) fn load() -> Result<PumpMap, String> {
        let path = crate::eha::library_dir().join("pump_torque.csv");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let rows: Vec<Vec<f64>> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .map(|l| {
                l.split(',')
                    .map(|c| c.trim().parse::<f64>().unwrap_or(f64::NAN))
                    .collect::<Vec<f64>>()
            })
            .filter(|r| r.iter().any(|v| v.is_finite()))
            .collect();
        let (rpm, bar) = (2.0 * PI / 60.0, 1e5);
        let u2: Vec<f64> = rows[0][1..].iter().map(|v| v * bar).collect();
        let u1: Vec<f64> = rows[1..].iter().map(|r| r[0] * rpm).collect();
        let values: Vec<f64> = rows[1..].iter().flat_map(|r| r[1..].to_vec()).collect();
        let (n1, n2) = (u1.len(), u2.len());
        if n1 > MAX_GRID || n2 > MAX_GRID || values.len() != n1 * n2 {
            return Err("pump map: unexpected grid".into());
        }
        let mut slopes = vec![0.0; n1 * n2];
        let mut column = [0.0; MAX_GRID];
        for j in 0..n2 {
            for i in 0..n1 {
                column[i] = values[i * n2 + j];
            }
            akima_slopes(&u1, &column[..n1], &mut slopes[j * n1..(j + 1) * n1]);
        }
        Ok(PumpMap { u1, u2, values, slopes })
    }

    /// Along speed on every pressure grid line: values and speed derivatives.
    fn lines(&self, w: f64, along: &mut [f64], along_d: &mut [f64]) {
        let (n1, n2) = (self.u1.len(), self.u2.len());
        let mut column = [0.0; MAX_GRID];
        for j in 0..n2 {
            for i in 0..n1 {
                column[i] = self.values[i * n2 + j];
            }
            let (v, d) = hermite(&self.u1, &column[..n1], &self.slopes[j * n1..(j + 1) * n1], w);
            along[j] = v;
            along_d[j] = d;
        }
    }

    pub(super) fn value(&self, w: f64, dp: f64) -> f64 {
        let n2 = self.u2.len();
        let (mut along, mut along_d, mut s) = ([0.0; MAX_GRID], [0.0; MAX_GRID], [0.0; MAX_GRID]);
        self.lines(w, &mut along, &mut along_d);
        akima_slopes(&self.u2, &along[..n2], &mut s);
        hermite(&self.u2, &along[..n2], &s[..n2], dp).0
    }

    /// Value, d/dw and d/d(dp).
    pub(super) fn with_partials(&self, w: f64, dp: f64) -> (f64, f64, f64) {
        let n2 = self.u2.len();
        let (mut along, mut along_d, mut s) = ([0.0; MAX_GRID], [0.0; MAX_GRID], [0.0; MAX_GRID]);
        self.lines(w, &mut along, &mut along_d);
        akima_slopes(&self.u2, &along[..n2], &mut s);
        let (v, d_dp) = hermite(&self.u2, &along[..n2], &s[..n2], dp);
        akima_slopes(&self.u2, &along_d[..n2], &mut s);
        let (d_w, _) = hermite(&self.u2, &along_d[..n2], &s[..n2], dp);
        (v, d_w, d_dp)
    }
}
