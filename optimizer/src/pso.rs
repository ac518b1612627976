//! Particle swarm optimization, deterministic for a seed whatever the thread count.
//!
//! Global-best PSO with inertia: `v ← w v + c1 r1 (p - x) + c2 r2 (g - x)`,
//! `x ← x + v`, with `r1`, `r2` uniform per dimension, `p` the particle's best and `g`
//! the swarm's best position. Particles move in unit coordinates `u ∈ [0, 1]` per
//! dimension, mapped to a parameter linearly or logarithmically ([`Scale`]); on a log
//! scale a range of 0.001–1000× is six equal decades, where a linear one would put
//! all but 0.1 % of the particles above 1×. Velocities are limited to half the unit
//! range; a particle that hits a wall stops there in that dimension. A particle
//! whose every evaluation failed (`+∞`) is drawn to the swarm's best twice over
//! instead of back to the failed point it started from.
//!
//! Determinism: the random numbers of particle `i` in generation `k` come from a
//! ChaCha8 stream seeded with `seed` on stream `k << 32 | i` (generation 0 is the
//! initialization). Costs are computed in parallel (rayon) but collected in particle
//! order, and bests are updated sequentially with ties going to the lower index, so
//! neither the thread count nor the schedule can change a result.
//!
//! A generation is one evaluated swarm: `generations = 10` evaluates the initial
//! swarm and nine moves. The start position (the reference of a loop), if given, is
//! particle 0 of the initial swarm, so a loop never ends worse than its reference.
//! The whole [`Swarm`] serializes (TOML keeps `inf` costs), for checkpoints.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How a dimension's unit coordinate maps to the parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    Linear,
    Log,
    /// Log when the bounds are positive and span at least two decades, else linear.
    Auto,
}

/// One searched parameter: `lo ≤ x ≤ hi`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dimension {
    pub lo: f64,
    pub hi: f64,
    /// Resolved: never `Auto`.
    pub scale: Scale,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DimensionError {
    #[error("bounds [{0}, {1}] are not an interval: the lower bound must be below the upper one")]
    Empty(f64, f64),
    #[error("bounds [{0}, {1}] cannot be searched on a log scale: both must be positive")]
    LogOfNonPositive(f64, f64),
}

impl Dimension {
    pub fn new(lo: f64, hi: f64, scale: Scale) -> Result<Dimension, DimensionError> {
        if !lo.is_finite() || !hi.is_finite() || lo >= hi {
            return Err(DimensionError::Empty(lo, hi));
        }
        let scale = match scale {
            Scale::Auto if lo > 0.0 && hi / lo >= 100.0 => Scale::Log,
            Scale::Auto => Scale::Linear,
            Scale::Log if lo <= 0.0 => return Err(DimensionError::LogOfNonPositive(lo, hi)),
            s => s,
        };
        Ok(Dimension { lo, hi, scale })
    }

    pub fn value(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Log => self.lo * (self.hi / self.lo).powf(u),
            _ => self.lo + u * (self.hi - self.lo),
        }
    }

    /// The unit coordinate of `x`, clamped into the bounds.
    pub fn unit(&self, x: f64) -> f64 {
        let x = x.clamp(self.lo, self.hi);
        let u = match self.scale {
            Scale::Log => (x / self.lo).ln() / (self.hi / self.lo).ln(),
            _ => (x - self.lo) / (self.hi - self.lo),
        };
        u.clamp(0.0, 1.0)
    }
}

/// PSO settings; the defaults are the paper's Table 2 (125 particles, 10
/// generations) with Clerc's constriction coefficients (the paper gives none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    pub population: usize,
    pub generations: usize,
    pub inertia: f64,
    pub c1: f64,
    pub c2: f64,
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            population: 125,
            generations: 10,
            inertia: 0.7298,
            c1: 1.49618,
            c2: 1.49618,
            seed: 1,
        }
    }
}

/// What the swarm minimizes. Each rayon job gets its own `Worker` (for a model: a
/// clone of the compiled model to `set` parameters on).
pub trait Objective: Sync {
    type Worker: Send;
    fn worker(&self) -> Self::Worker;
    /// The cost at parameter values `x`; `+∞` (or NaN) for a failed evaluation.
    fn cost(&self, worker: &mut Self::Worker, x: &[f64]) -> f64;
    /// Polled after each evaluation: true discards the generation under way.
    fn cancelled(&self) -> bool {
        false
    }
    /// The costs of a whole generation at once, in point order, for an objective
    /// that evaluates elsewhere (a cluster); `None`: one rayon job per point.
    fn costs(&self, _points: &[Vec<f64>]) -> Option<Vec<f64>> {
        None
    }
}

/// The generation under way was cancelled; the swarm is as it was before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled")]
pub struct Cancelled;

const VELOCITY_LIMIT: f64 = 0.5;

/// The state of a run, between generations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Swarm {
    pub settings: Settings,
    pub space: Vec<Dimension>,
    /// Generations evaluated so far.
    pub generation: usize,
    /// Unit coordinates to evaluate next, per particle.
    pub position: Vec<Vec<f64>>,
    pub velocity: Vec<Vec<f64>>,
    pub best_position: Vec<Vec<f64>>,
    pub best_cost: Vec<f64>,
    pub global_position: Vec<f64>,
    pub global_cost: f64,
    pub evaluations: usize,
    /// Evaluations that returned no finite cost.
    pub failures: usize,
}

fn stream(seed: u64, generation: usize, particle: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((generation as u64) << 32) | particle as u64);
    rng
}

impl Swarm {
    /// The initial swarm; `start` (parameter values) becomes particle 0.
    pub fn new(space: Vec<Dimension>, settings: Settings, start: Option<&[f64]>) -> Swarm {
        let n = settings.population.max(1);
        let d = space.len();
        let mut position = Vec::with_capacity(n);
        let mut velocity = Vec::with_capacity(n);
        for i in 0..n {
            let mut rng = stream(settings.seed, 0, i);
            let x: Vec<f64> = match start {
                Some(s) if i == 0 => space.iter().zip(s).map(|(dim, &v)| dim.unit(v)).collect(),
                _ => (0..d).map(|_| rng.random::<f64>()).collect(),
            };
            // Half the way to a random point of the space, as in SPSO 2011.
            let v = x.iter().map(|&u| (rng.random::<f64>() - u) / 2.0).collect();
            position.push(x);
            velocity.push(v);
        }
        Swarm {
            best_position: position.clone(),
            best_cost: vec![f64::INFINITY; n],
            global_position: position[0].clone(),
            global_cost: f64::INFINITY,
            settings,
            space,
            generation: 0,
            position,
            velocity,
            evaluations: 0,
            failures: 0,
        }
    }

    pub fn done(&self) -> bool {
        self.generation >= self.settings.generations
    }

    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.space.iter().zip(u).map(|(d, &u)| d.value(u)).collect()
    }

    /// The best parameter values found and their cost (`+∞` before any success).
    pub fn best(&self) -> (Vec<f64>, f64) {
        (self.values(&self.global_position), self.global_cost)
    }

    /// Evaluates the current swarm, updates the bests, and moves the particles if
    /// generations remain. `on_evaluation` is called after each evaluation (progress).
    pub fn step<O: Objective>(&mut self, objective: &O, on_evaluation: &(dyn Fn() + Sync)) -> Result<(), Cancelled> {
        let points: Vec<Vec<f64>> = self.position.iter().map(|u| self.values(u)).collect();
        let failed_as_infinite = |c: f64| if c.is_nan() { f64::INFINITY } else { c };
        let costs: Vec<f64> = match objective.costs(&points) {
            Some(costs) => {
                costs.iter().for_each(|_| on_evaluation());
                costs.into_iter().map(failed_as_infinite).collect()
            }
            None => points
                .par_iter()
                .map_init(
                    || objective.worker(),
                    |worker, x| {
                        if objective.cancelled() {
                            return f64::NAN;
                        }
                        let c = objective.cost(worker, x);
                        on_evaluation();
                        failed_as_infinite(c)
                    },
                )
                .collect(),
        };
        if objective.cancelled() {
            return Err(Cancelled);
        }
        self.evaluations += costs.len();
        self.failures += costs.iter().filter(|c| !c.is_finite()).count();
        for (i, &c) in costs.iter().enumerate() {
            if c < self.best_cost[i] {
                self.best_cost[i] = c;
                self.best_position[i] = self.position[i].clone();
            }
            if c < self.global_cost {
                self.global_cost = c;
                self.global_position = self.position[i].clone();
            }
        }
        self.generation += 1;
        if !self.done() {
            self.advance();
        }
        Ok(())
    }

    fn advance(&mut self) {
        let Settings {
            inertia: w,
            c1,
            c2,
            seed,
            ..
        } = self.settings;
        for i in 0..self.position.len() {
            let mut rng = stream(seed, self.generation, i);
            // A particle that has only failed has no best of its own worth returning to.
            let own = if self.best_cost[i].is_finite() {
                &self.best_position[i]
            } else {
                &self.global_position
            };
            let dimensions = self.position[i]
                .iter_mut()
                .zip(&mut self.velocity[i])
                .zip(own.iter().zip(&self.global_position));
            for ((x, v), (&p, &g)) in dimensions {
                let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                let step = (w * *v + c1 * r1 * (p - *x) + c2 * r2 * (g - *x)).clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
                let moved = *x + step;
                (*x, *v) = if moved < 0.0 {
                    (0.0, 0.0)
                } else if moved > 1.0 {
                    (1.0, 0.0)
                } else {
                    (moved, step)
                };
            }
        }
    }

    /// Steps until done.
    pub fn run<O: Objective>(&mut self, objective: &O) -> Result<(), Cancelled> {
        while !self.done() {
            self.step(objective, &|| {})?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plain function as an objective.
    struct Function<F>(F);

    impl<F: Fn(&[f64]) -> f64 + Sync> Objective for Function<F> {
        type Worker = ();
        fn worker(&self) {}
        fn cost(&self, _: &mut (), x: &[f64]) -> f64 {
            (self.0)(x)
        }
    }

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2)
    }

    fn space(d: usize, lo: f64, hi: f64) -> Vec<Dimension> {
        (0..d)
            .map(|_| Dimension::new(lo, hi, Scale::Linear).unwrap_or_else(|e| panic!("{e}")))
            .collect()
    }

    fn settings(population: usize, generations: usize, seed: u64) -> Settings {
        Settings {
            population,
            generations,
            seed,
            ..Settings::default()
        }
    }

    #[test]
    fn finds_the_minimum_of_the_sphere() {
        let mut swarm = Swarm::new(space(4, -5.0, 5.0), settings(40, 150, 7), None);
        assert_eq!(swarm.run(&Function(sphere)), Ok(()));
        let (x, cost) = swarm.best();
        assert!(cost < 1e-8, "sphere minimum {cost} at {x:?}");
        assert_eq!(swarm.evaluations, 40 * 150);
    }

    #[test]
    fn finds_the_minimum_of_rosenbrock() {
        let mut swarm = Swarm::new(space(2, -2.0, 2.0), settings(40, 200, 3), None);
        assert_eq!(swarm.run(&Function(rosenbrock)), Ok(()));
        let (x, cost) = swarm.best();
        assert!(
            cost < 1e-6 && (x[0] - 1.0).abs() < 1e-2 && (x[1] - 1.0).abs() < 2e-2,
            "rosenbrock {cost} at {x:?}"
        );
    }

    #[test]
    fn log_scale_spans_decades_evenly() {
        let d = Dimension::new(1e-3, 1e3, Scale::Auto).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(d.scale, Scale::Log);
        assert!((d.value(0.5) - 1.0).abs() < 1e-12);
        assert!((d.unit(10.0) - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!(
            Dimension::new(0.5, 2.0, Scale::Auto).map(|d| d.scale),
            Ok(Scale::Linear)
        );
        assert_eq!(
            Dimension::new(-1.0, 2.0, Scale::Log),
            Err(DimensionError::LogOfNonPositive(-1.0, 2.0))
        );
        assert_eq!(
            Dimension::new(2.0, 2.0, Scale::Linear),
            Err(DimensionError::Empty(2.0, 2.0))
        );
    }

    fn run_on(threads: usize, seed: u64) -> Swarm {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap_or_else(|e| panic!("{e}"));
        pool.install(|| {
            let mut swarm = Swarm::new(space(2, -2.0, 2.0), settings(30, 25, seed), None);
            let _ = swarm.run(&Function(rosenbrock));
            swarm
        })
    }

    #[test]
    fn same_seed_same_result_on_one_and_two_threads() {
        let one = run_on(1, 11);
        let two = run_on(2, 11);
        assert_eq!(one, two);
        assert_ne!(one.global_position, run_on(2, 12).global_position);
    }

    #[test]
    fn a_checkpoint_resumes_to_the_same_result() {
        let mut straight = Swarm::new(space(4, -5.0, 5.0), settings(20, 12, 5), None);
        let _ = straight.run(&Function(sphere));
        let mut first = Swarm::new(space(4, -5.0, 5.0), settings(20, 12, 5), None);
        for _ in 0..5 {
            let _ = first.step(&Function(sphere), &|| {});
        }
        let text = toml::to_string(&first).unwrap_or_else(|e| panic!("{e}"));
        let mut resumed: Swarm = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(resumed, first);
        let _ = resumed.run(&Function(sphere));
        assert_eq!(resumed, straight);
    }

    #[test]
    fn failures_are_counted_not_fatal_and_the_start_is_kept() {
        // Half the space fails; the start point is the best feasible point.
        let f = Function(|x: &[f64]| if x[0] > 0.0 { f64::INFINITY } else { (x[0] + 1.0).abs() });
        let mut swarm = Swarm::new(space(1, -2.0, 2.0), settings(10, 3, 1), Some(&[-1.0]));
        assert_eq!(swarm.run(&f), Ok(()));
        assert!(swarm.failures > 0 && swarm.failures < swarm.evaluations);
        assert_eq!(swarm.best(), (vec![-1.0], 0.0));
    }

    struct CancelAfter(std::sync::atomic::AtomicUsize);

    impl Objective for CancelAfter {
        type Worker = ();
        fn worker(&self) {}
        fn cost(&self, _: &mut (), x: &[f64]) -> f64 {
            self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            sphere(x)
        }
        fn cancelled(&self) -> bool {
            self.0.load(std::sync::atomic::Ordering::SeqCst) >= 25
        }
    }

    #[test]
    fn cancelling_discards_the_generation_under_way() {
        let mut swarm = Swarm::new(space(2, -1.0, 1.0), settings(10, 5, 1), None);
        let objective = CancelAfter(Default::default());
        assert_eq!(swarm.run(&objective), Err(Cancelled));
        assert_eq!((swarm.generation, swarm.evaluations), (2, 20));
    }
}
