//! The cost functions of Dörr et al. 2022, Eq. 12–14, and the readings taken where
//! the paper leaves them open.
//!
//! - Eq. 12, the main criterion: `f1(x, x_ref, α, g) = exp(α |x - g·x_ref| / x_ref)`,
//!   a valley with its floor (1) at the target `g·x_ref`: `g = 0.8` asks for a 20 %
//!   lower value than the reference, and overshooting the target costs as much as
//!   falling short of it.
//! - Eq. 13, a secondary criterion: `f2(x, x_ref, α) = exp(α (x - x_ref) / x_ref)`,
//!   decreasing towards lower values, 1 at the reference.
//! - Eq. 14, `F = Π_{i∈A} f1 · Π_{k∈B} f2 · f3`. The paper passes `g` to `f2` and
//!   only `α_i` to `f1`, and writes "A ∩ B" with no right-hand side; read here as
//!   `f1` taking `g`, `f2` not, and `A ∩ B = ∅`: a criterion is either main or
//!   secondary in a loop. Every criterion has its own `α`.
//! - `f3(s)`, "stability criteria and nonlinear boundary conditions", has no formula
//!   in the paper. Here an unstable run ([`crate::criteria::Criteria::stable`]) costs
//!   `+∞`, and each bound `min ≤ x ≤ max` on a criterion adds
//!   `exp(α_c · violation / |limit|)`: a soft wall that still ranks two violating
//!   particles by how far they are out.
//! - The system characterization uses "only the ITSE criterion" with `g = 1`. A
//!   valley at `1·x_ref` would ask for the reference's own ITSE, which contradicts the
//!   purpose of the step (a better starting point than Ziegler–Nichols), so a main
//!   criterion can instead be minimized: [`Shape::Minimize`] applies `f2` to it.
//! - The paper does not give `α`. Defaults (set by the study file, see
//!   `crate::study`) are 30 for a main criterion, 1 for a secondary one and 10 for a
//!   bound. With `g = 0.8` the reference then costs `e^6` in its main criterion, so
//!   reaching the target outweighs a doubling of all four secondary criteria, as the
//!   paper's "search on the Pareto front around the desired value" asks; with 10
//!   (`e^2`) the loops of the test study often stayed at their reference, the
//!   secondary cost of a 20 % faster rise eating the reward.
//!
//! The optimizer minimizes `ln F`, the sum of the exponents: the same ranking as
//! `F` (PSO only compares costs), without overflow for the far corners of a search
//! space spanning six decades. A reference below the criterion's floor is replaced by
//! the floor in the denominators, so a reference overshoot of 0 does not divide by 0.

use serde::{Deserialize, Serialize};

/// How the main criterion is scored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Eq. 12: a valley around `g·x_ref`.
    Valley { g: f64 },
    /// Eq. 13 on the main criterion: lower is better without a target.
    Minimize,
    /// Eq. 12's valley around an absolute value instead of `g·x_ref`, normalized by
    /// that value: a calibration target (a measured period, a known steady state).
    Target { value: f64 },
}

/// A main criterion of a loop (the set `A` of Eq. 14).
#[derive(Clone, Debug, PartialEq)]
pub struct Main {
    pub criterion: usize,
    pub alpha: f64,
    pub shape: Shape,
}

/// A secondary criterion (the set `B` of Eq. 14).
#[derive(Clone, Debug, PartialEq)]
pub struct Secondary {
    pub criterion: usize,
    pub alpha: f64,
}

/// A bound on a criterion, part of `f3`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    pub criterion: usize,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub alpha: f64,
}

/// The cost function of one optimization loop.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Cost {
    pub main: Vec<Main>,
    pub secondary: Vec<Secondary>,
    pub bounds: Vec<Bound>,
}

/// Eq. 12 as printed.
pub fn f1(x: f64, x_ref: f64, alpha: f64, g: f64) -> f64 {
    (alpha * ((x - g * x_ref) / x_ref).abs()).exp()
}

/// Eq. 13 as printed.
pub fn f2(x: f64, x_ref: f64, alpha: f64) -> f64 {
    (alpha * (x - x_ref) / x_ref).exp()
}

fn normalizer(value: f64, floor: f64) -> f64 {
    value.abs().max(floor)
}

impl Cost {
    /// `ln F` for criteria `values` against the `reference` values (both in the order
    /// of the criteria list, `floors` likewise); `+∞` for an unstable run.
    pub fn ln_cost(&self, values: &[f64], reference: &[f64], floors: &[f64], stable: bool) -> f64 {
        if !stable {
            return f64::INFINITY;
        }
        let relative = |k: usize, target: f64| (values[k] - target) / normalizer(reference[k], floors[k]);
        let main: f64 = self
            .main
            .iter()
            .map(|m| match m.shape {
                Shape::Valley { g } => m.alpha * relative(m.criterion, g * reference[m.criterion]).abs(),
                Shape::Minimize => m.alpha * relative(m.criterion, reference[m.criterion]),
                Shape::Target { value } => {
                    m.alpha * ((values[m.criterion] - value) / normalizer(value, floors[m.criterion])).abs()
                }
            })
            .sum();
        let secondary: f64 = self
            .secondary
            .iter()
            .map(|s| s.alpha * relative(s.criterion, reference[s.criterion]))
            .sum();
        let cost = main + secondary + self.ln_bounds(values, floors);
        // A NaN criterion (0/0 in a degenerate run) must lose, not poison comparisons.
        if cost.is_nan() {
            f64::INFINITY
        } else {
            cost
        }
    }

    /// The bound part of `ln f3`: `α · violation / |limit|` per violated bound.
    fn ln_bounds(&self, values: &[f64], floors: &[f64]) -> f64 {
        self.bounds
            .iter()
            .map(|b| {
                let x = values[b.criterion];
                let over = b
                    .max
                    .map_or(0.0, |max| (x - max).max(0.0) / normalizer(max, floors[b.criterion]));
                let under = b
                    .min
                    .map_or(0.0, |min| (min - x).max(0.0) / normalizer(min, floors[b.criterion]));
                b.alpha * (over + under)
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} is not {b}");
    }

    #[test]
    fn valley_has_its_floor_at_the_target() {
        assert_eq!(f1(0.8, 1.0, 10.0, 0.8), 1.0);
        close(f1(1.0, 1.0, 10.0, 0.8), (10.0f64 * 0.2).exp());
        close(f1(0.6, 1.0, 10.0, 0.8), (10.0f64 * 0.2).exp());
        assert!(f2(0.5, 1.0, 1.0) < f2(1.0, 1.0, 1.0) && f2(1.0, 1.0, 1.0) == 1.0);
    }

    #[test]
    fn ln_cost_is_the_log_of_the_product() {
        // Criteria 0 (main, valley g = 0.8), 1 and 2 (secondary), bound on 2.
        let cost = Cost {
            main: vec![Main {
                criterion: 0,
                alpha: 10.0,
                shape: Shape::Valley { g: 0.8 },
            }],
            secondary: vec![
                Secondary {
                    criterion: 1,
                    alpha: 1.0,
                },
                Secondary {
                    criterion: 2,
                    alpha: 2.0,
                },
            ],
            bounds: vec![Bound {
                criterion: 2,
                min: None,
                max: Some(3.0),
                alpha: 5.0,
            }],
        };
        let reference = [2.0, 4.0, 1.0];
        let values = [1.5, 5.0, 3.5];
        let floors = [1e-12; 3];
        let f3 = (5.0f64 * 0.5 / 3.0).exp();
        let product = f1(1.5, 2.0, 10.0, 0.8) * f2(5.0, 4.0, 1.0) * f2(3.5, 1.0, 2.0) * f3;
        close(cost.ln_cost(&values, &reference, &floors, true), product.ln());
        assert_eq!(cost.ln_cost(&values, &reference, &floors, false), f64::INFINITY);
    }

    #[test]
    fn minimize_is_f2_on_the_main_criterion() {
        let cost = Cost {
            main: vec![Main {
                criterion: 0,
                alpha: 3.0,
                shape: Shape::Minimize,
            }],
            ..Cost::default()
        };
        close(cost.ln_cost(&[0.5], &[2.0], &[0.0], true), f2(0.5, 2.0, 3.0).ln());
    }

    #[test]
    fn a_target_is_a_valley_at_an_absolute_value() {
        // Calibration: a period of 5.8 ms asked, whatever the reference.
        let cost = Cost {
            main: vec![Main {
                criterion: 0,
                alpha: 30.0,
                shape: Shape::Target { value: 5.8e-3 },
            }],
            ..Cost::default()
        };
        assert_eq!(cost.ln_cost(&[5.8e-3], &[17e-3], &[1e-12], true), 0.0);
        close(cost.ln_cost(&[8.7e-3], &[1.0], &[1e-12], true), 30.0 * 0.5);
        close(cost.ln_cost(&[2.9e-3], &[1.0], &[1e-12], true), 30.0 * 0.5);
    }

    #[test]
    fn a_zero_reference_is_normalized_by_the_floor() {
        let cost = Cost {
            secondary: vec![Secondary {
                criterion: 0,
                alpha: 1.0,
            }],
            ..Cost::default()
        };
        close(cost.ln_cost(&[0.05], &[0.0], &[0.01], true), 5.0);
    }
}
