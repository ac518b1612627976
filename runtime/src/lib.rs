//! The simulation runtime: a compiled model as a problem for the solvers, its
//! consistent initialization (`init`), the one event loop (`simulation`, over
//! `sim`'s system and recorder, with `events` and `relations`) and the drivers it
//! runs on (`driver`: IDA on the residual, the ODE solvers on the model's
//! `ode_form`, or an importer's integrator for FMI Model Exchange). It knows
//! nothing of source files or the command line; the `ehac` library builds its API
//! on it.

mod driver;
mod events;
mod init;
pub mod limits;
mod linearize;
mod ode_form;
mod ode_jacobian;
pub mod params;
mod relations;
mod sim;
mod simulation;

pub use driver::Solver;
pub use ehac_solver::{LinearSolverKind, SolverStats};
/// The dense linear algebra of [`Linearization`]'s matrices.
pub use faer;
pub use linearize::{linearize, Linearization, Mode, OperatingPoint};
pub use ode_form::admits;
pub use sim::{matches, solver_error, Native, SimOptions, SimResult, System, Terminated};
pub use simulation::{simulate, Simulation, Stopped, INTERRUPTED};
