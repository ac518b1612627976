//! The `.eham` front end: source files, the pest grammar lowered at once to a typed
//! AST with spans, SI units and dimensions, and diagnostics as plain data.
//!
//! pest stays inside this crate: nothing outside sees a `Pair<Rule>`.

pub mod ast;
pub mod diagnostic;
pub mod parser;
pub mod source;
pub mod units;

pub use diagnostic::{Diagnostic, Diagnostics, Label, Severity};
pub use parser::parse_file;
pub use source::{FileId, SourceMap, Span};
