//! Lookup tables: 1-D and 2-D, linear or Akima interpolation.
//!
//! Extrapolation rule: outside the data range a table continues linearly with the
//! slope it has at the boundary (the end segment's slope for linear tables, the
//! Akima node slope for Akima tables), so values and first derivatives stay
//! continuous and nothing blows up far from the data.
//!
//! 2-D tables interpolate along the first input on every grid line of the second,
//! then along the second input through those values, with the same method.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Linear,
    Akima,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub method: Method,
    pub u1: Vec<f64>,
    /// Grid of the second input; empty for a 1-D table.
    pub u2: Vec<f64>,
    /// 1-D: one value per `u1`; 2-D: row-major, `values[i * u2.len() + j]`.
    pub values: Vec<f64>,
    /// Node slopes along `u1`: per grid line `j` of `u2`, `slopes[j * u1.len() + i]`.
    slopes: Vec<f64>,
    /// The values again by grid line of `u2` (`columns[j * u1.len() + i]`), so the
    /// 2-D evaluation reads each line as one slice.
    columns: Vec<f64>,
}

impl Table {
    pub fn new_1d(method: Method, x: Vec<f64>, y: Vec<f64>) -> Result<Table, String> {
        check_grid(&x, "the first column")?;
        if y.len() != x.len() {
            return Err("every row needs two values: x and y".into());
        }
        let slopes = node_slopes(method, &x, &y);
        Ok(Table {
            method,
            u1: x,
            u2: Vec::new(),
            values: y,
            slopes,
            columns: Vec::new(),
        })
    }

    pub fn new_2d(method: Method, u1: Vec<f64>, u2: Vec<f64>, values: Vec<f64>) -> Result<Table, String> {
        check_grid(&u1, "the first column")?;
        check_grid(&u2, "the first row")?;
        if values.len() != u1.len() * u2.len() {
            return Err(format!(
                "a {}x{} grid needs {} values",
                u1.len(),
                u2.len(),
                u1.len() * u2.len()
            ));
        }
        let mut slopes = Vec::with_capacity(values.len());
        let mut columns = Vec::with_capacity(values.len());
        for j in 0..u2.len() {
            let column: Vec<f64> = (0..u1.len()).map(|i| values[i * u2.len() + j]).collect();
            slopes.extend(node_slopes(method, &u1, &column));
            columns.extend(column);
        }
        Ok(Table {
            method,
            u1,
            u2,
            values,
            slopes,
            columns,
        })
    }

    pub fn is_2d(&self) -> bool {
        !self.u2.is_empty()
    }

    /// The table's value (`deriv = 0`) or its partial derivative with respect to the
    /// first (`1`) or second (`2`) input.
    pub fn eval(&self, a: f64, b: f64, deriv: u8) -> f64 {
        if !self.is_2d() {
            let (v, d) = interpolate(self.method, &self.u1, &self.values, &self.slopes, a);
            return if deriv == 0 { v } else { d };
        }
        self.with_lines(a, |along, along_d, slopes| {
            let line = if deriv == 1 { along_d } else { along };
            self.across(line, slopes, b, deriv == 2)
        })
    }

    /// Both partial derivatives of a 2-D table, bit for bit `eval(a, b, 1)` and
    /// `eval(a, b, 2)`, from one interpolation along every grid line instead of two:
    /// a Jacobian needs both at the same point.
    pub fn partials(&self, a: f64, b: f64) -> (f64, f64) {
        self.with_lines(a, |along, along_d, slopes| {
            (
                self.across(along_d, slopes, b, false),
                self.across(along, slopes, b, true),
            )
        })
    }

    /// Interpolates every grid line of a 2-D table at `a` (values and derivatives
    /// along the first input) and hands them to `f` with scratch for node slopes.
    fn with_lines<R>(&self, a: f64, f: impl FnOnce(&[f64], &[f64], &mut [f64]) -> R) -> R {
        let (n1, n2) = (self.u1.len(), self.u2.len());
        // Scratch on the stack for the usual map sizes: this runs in every residual.
        let mut stack = [0.0f64; 3 * 32];
        let mut heap = Vec::new();
        let scratch: &mut [f64] = if 3 * n2 <= stack.len() {
            &mut stack[..3 * n2]
        } else {
            heap.resize(3 * n2, 0.0);
            &mut heap
        };
        let (along, rest) = scratch.split_at_mut(n2);
        let (along_d, slopes) = rest.split_at_mut(n2);
        for j in 0..n2 {
            let column = &self.columns[j * n1..(j + 1) * n1];
            let (v, d) = interpolate(self.method, &self.u1, column, &self.slopes[j * n1..(j + 1) * n1], a);
            along[j] = v;
            along_d[j] = d;
        }
        f(along, along_d, slopes)
    }

    /// Interpolation across the grid lines at `b`: the value, or the derivative.
    fn across(&self, line: &[f64], slopes: &mut [f64], b: f64, derivative: bool) -> f64 {
        node_slopes_into(self.method, &self.u2, line, slopes);
        let (v, d) = interpolate(self.method, &self.u2, line, slopes, b);
        if derivative {
            d
        } else {
            v
        }
    }
}

fn check_grid(x: &[f64], what: &str) -> Result<(), String> {
    if x.len() < 2 {
        return Err(format!("{what} needs at least two grid points"));
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(format!("{what} has a value that is not a number"));
    }
    if x.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!("{what} must be strictly increasing"));
    }
    Ok(())
}

/// Slopes at the nodes: Akima's weighted average of neighbouring segment slopes
/// (ends extended by the usual parabolic rule), or the segment slopes for linear
/// tables (only the end ones are used, for extrapolation).
fn node_slopes(method: Method, x: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    node_slopes_into(method, x, y, &mut out);
    out
}

/// [`node_slopes`] into `out`, without allocating: the 2-D evaluation runs it on
/// every call.
fn node_slopes_into(method: Method, x: &[f64], y: &[f64], out: &mut [f64]) {
    let n = x.len();
    let m = |k: usize| (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    if method == Method::Linear || n == 2 {
        for (i, o) in out.iter_mut().enumerate() {
            *o = m(i.min(n - 2));
        }
        return;
    }
    // Segment slopes with two ghost segments at each end: ext(k + 2) = m(k).
    let ext = |k: usize| -> f64 {
        match k {
            0 => 2.0 * (2.0 * m(0) - m(1)) - m(0),
            1 => 2.0 * m(0) - m(1),
            k if k == n + 1 => 2.0 * m(n - 2) - m(n - 3),
            k if k == n + 2 => 2.0 * (2.0 * m(n - 2) - m(n - 3)) - m(n - 2),
            k => m(k - 2),
        }
    };
    for (i, o) in out.iter_mut().enumerate() {
        let (m0, m1, m2, m3) = (ext(i), ext(i + 1), ext(i + 2), ext(i + 3));
        let (w1, w2) = ((m3 - m2).abs(), (m1 - m0).abs());
        *o = if w1 + w2 == 0.0 {
            0.5 * (m1 + m2)
        } else {
            (w1 * m1 + w2 * m2) / (w1 + w2)
        };
    }
}

/// Value and derivative at `xq`: piecewise linear or cubic Hermite with the node
/// slopes inside, linear extrapolation with the boundary slope outside.
fn interpolate(method: Method, x: &[f64], y: &[f64], slopes: &[f64], xq: f64) -> (f64, f64) {
    let n = x.len();
    if xq <= x[0] {
        return (y[0] + slopes[0] * (xq - x[0]), slopes[0]);
    }
    if xq >= x[n - 1] {
        return (y[n - 1] + slopes[n - 1] * (xq - x[n - 1]), slopes[n - 1]);
    }
    let i = x.partition_point(|&v| v <= xq).saturating_sub(1).min(n - 2);
    let h = x[i + 1] - x[i];
    if method == Method::Linear {
        let m = (y[i + 1] - y[i]) / h;
        return (y[i] + m * (xq - x[i]), m);
    }
    let t = (xq - x[i]) / h;
    let (s0, s1) = (slopes[i], slopes[i + 1]);
    let h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t);
    let h10 = t * (1.0 - t) * (1.0 - t);
    let h01 = t * t * (3.0 - 2.0 * t);
    let h11 = t * t * (t - 1.0);
    let value = h00 * y[i] + h10 * h * s0 + h01 * y[i + 1] + h11 * h * s1;
    let d00 = 6.0 * t * (t - 1.0) / h;
    let d10 = (1.0 - t) * (1.0 - 3.0 * t);
    let d11 = t * (3.0 * t - 2.0);
    let deriv = d00 * (y[i] - y[i + 1]) + d10 * s0 + d11 * s1;
    (value, deriv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn akima_reproduces_lines_and_known_values() {
        // On collinear data Akima is exact, inside and (by the rule) outside.
        let t = Table::new_1d(Method::Akima, vec![0.0, 1.0, 2.0, 3.0], vec![1.0, 3.0, 5.0, 7.0]).unwrap();
        for x in [-1.0, 0.5, 1.7, 2.2, 4.0] {
            assert!((t.eval(x, 0.0, 0) - (1.0 + 2.0 * x)).abs() < 1e-12);
            assert!((t.eval(x, 0.0, 1) - 2.0).abs() < 1e-12);
        }
        // Akima's 1970 example: a step-like data set, where the spline stays flat on
        // the flat parts (no overshoot), unlike a natural cubic spline.
        let x = vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let y = vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let t = Table::new_1d(Method::Akima, x, y).unwrap();
        assert_eq!(t.eval(0.5, 0.0, 0), 0.0);
        assert_eq!(t.eval(1.5, 0.0, 0), 0.0);
        assert_eq!(t.eval(4.5, 0.0, 0), 1.0);
        // Symmetric about (2.5, 0.5) with slope 0 at the nodes 2 and 3 ...
        assert!((t.eval(2.5, 0.0, 0) - 0.5).abs() < 1e-12);
        // ... so between them it is the Hermite cubic 3t^2 - 2t^3.
        let tq: f64 = 0.25;
        assert!((t.eval(2.25, 0.0, 0) - (3.0 * tq * tq - 2.0 * tq.powi(3))).abs() < 1e-12);
    }

    #[test]
    fn akima_node_slopes_match_the_formula() {
        // x = 0..4, y = x^2: segment slopes 1, 3, 5, 7; at node 2 the weights are
        // |7-5| and |3-1|, so the slope is (2*3 + 2*5)/4 = 4 = the true derivative.
        let t = Table::new_1d(
            Method::Akima,
            vec![0.0, 1.0, 2.0, 3.0, 4.0],
            vec![0.0, 1.0, 4.0, 9.0, 16.0],
        )
        .unwrap();
        assert!((t.eval(2.0, 0.0, 1) - 4.0).abs() < 1e-12);
        assert!((t.eval(2.0, 0.0, 0) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn linear_tables_interpolate_and_extrapolate() {
        let t = Table::new_1d(Method::Linear, vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 3.0]).unwrap();
        assert_eq!(t.eval(0.5, 0.0, 0), 1.0);
        assert_eq!(t.eval(2.0, 0.0, 0), 2.5);
        assert_eq!(t.eval(5.0, 0.0, 0), 4.0);
        assert_eq!(t.eval(-1.0, 0.0, 0), -2.0);
    }

    #[test]
    fn two_d_tables_are_exact_on_bilinear_data() {
        // f(a, b) = 1 + 2a + 3b + a b is reproduced by bilinear interpolation.
        let u1 = vec![0.0, 1.0, 2.0];
        let u2 = vec![0.0, 10.0];
        let f = |a: f64, b: f64| 1.0 + 2.0 * a + 3.0 * b + a * b;
        let values = u1.iter().flat_map(|&a| u2.iter().map(move |&b| f(a, b))).collect();
        let t = Table::new_2d(Method::Linear, u1, u2, values).unwrap();
        assert!((t.eval(1.5, 4.0, 0) - f(1.5, 4.0)).abs() < 1e-12);
        assert!((t.eval(1.5, 4.0, 1) - (2.0 + 4.0)).abs() < 1e-12);
        assert!((t.eval(1.5, 4.0, 2) - (3.0 + 1.5)).abs() < 1e-12);
    }

    #[test]
    fn partials_in_one_pass_equal_the_separate_ones() {
        let u1 = vec![-2.0, -0.5, 0.0, 1.0, 3.0];
        let u2 = vec![-1.0, 0.0, 0.5, 2.0];
        let values = (0..20).map(|k| ((k * 7) % 11) as f64 - 4.0).collect();
        let t = Table::new_2d(Method::Akima, u1, u2, values).unwrap();
        for (a, b) in [(-3.0, 0.2), (0.3, -2.0), (0.7, 0.7), (2.5, 3.0), (1.0, 0.5)] {
            let (d1, d2) = t.partials(a, b);
            assert_eq!(d1.to_bits(), t.eval(a, b, 1).to_bits());
            assert_eq!(d2.to_bits(), t.eval(a, b, 2).to_bits());
        }
    }

    #[test]
    fn bad_grids_are_rejected() {
        assert!(Table::new_1d(Method::Linear, vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(Table::new_1d(Method::Linear, vec![0.0], vec![1.0]).is_err());
    }
}
