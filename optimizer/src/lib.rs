//! Multi-criteria PID tuning by simulation, after Dörr et al. 2022 (Section 2.2): a
//! model is compiled once, Ziegler–Nichols gains are found by simulating the P-only
//! loop, and a sequence of PSO loops refines them, each loop scoring step-response
//! criteria against the previous loop's result with the paper's cost functions.
//!
//! - [`criteria`]: ITSE, rise time, settling time, overshoot, noise and user extremes
//!   of a [`ehac::SimResult`];
//! - [`cost`]: Eq. 12–14 (`f1`, `f2`, `f3`) and the readings of the paper's gaps;
//! - [`pso`]: a deterministic parallel particle swarm over any [`pso::Objective`];
//! - [`zn`]: the ultimate gain and period by bisection, and the tuning rules;
//! - [`study`]: the TOML study file;
//! - [`run`]: the study driver (progress, Ctrl-C, checkpoints, `--resume`);
//! - [`report`]: the table (CSV, Markdown) and the step-response plot (SVG).
//!
//! ```no_run
//! let study = ehac_optimize::Study::load("pid.toml".as_ref())?;
//! let report = ehac_optimize::run(&study, &ehac_optimize::RunOptions::default())?;
//! println!("{}", report.markdown());
//! # Ok::<(), ehac_optimize::Error>(())
//! ```

pub mod cost;
pub mod criteria;
pub mod pso;
pub mod report;
pub mod run;
pub mod study;
pub mod zn;

use std::path::PathBuf;

pub use report::Report;
pub use run::{run, Batch, RunOptions};
pub use study::Study;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A problem in the study file, at a line and column of it.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Study {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{0}")]
    Model(#[from] ehac::Error),
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("Ziegler–Nichols: {0}")]
    ZieglerNichols(#[from] zn::ZnError),
    /// The start or a loop's result cannot be simulated or measured.
    #[error("{stage}: {message}")]
    Stage { stage: String, message: String },
    #[error("checkpoint `{}`: {message}", path.display())]
    Checkpoint { path: PathBuf, message: String },
    #[error("cannot draw `{}`: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    #[error("cannot start {0} worker threads: {1}")]
    Threads(usize, String),
}
