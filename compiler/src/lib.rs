//! The ehac compiler: from parsed `.eham` files to a [`CompiledModel`].
//!
//! ```text
//! Library ──flatten──► FlatModel ─(reference)─alias──► Simplified ──structure──► Structured ──lower──► CompiledModel
//! ```
//! Each stage is a function from one plain-data IR to the next; see
//! `docs/architecture.md` for the invariants.

pub mod alias;
pub mod dump;
pub mod expr;
pub mod flat;
pub mod flatten;
pub mod graph;
pub mod library;
pub mod lower;
mod reference;
pub mod structure;
pub mod table;
pub mod tape;

use ehac_dsl::Diagnostics;

pub use flat::{Experiment, FlatModel};
pub use library::Library;
pub use lower::CompiledModel;

/// Every stage from the library to a compiled model. The library is dropped once
/// flattened: the later stages need only the flat model, and reuse its memory.
pub fn compile(library: Library, model: &str) -> Result<CompiledModel, Diagnostics> {
    compile_with(library, model, &[])
}

/// [`compile`] with structural parameters given new values (full names, SI).
pub fn compile_with(library: Library, model: &str, structural: &[(String, f64)]) -> Result<CompiledModel, Diagnostics> {
    let flat = flatten::flatten_with(&library, model, structural)?;
    drop(library);
    reference::check(&flat).into_result(())?;
    let simplified = alias::eliminate(flat);
    let structured = structure::analyze(simplified)?;
    lower::lower(structured)
}
