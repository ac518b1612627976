//! The formats a result file can be written in, chosen by the file's extension in
//! this one place, before a run starts, so that `-o results.mat` never quietly
//! gets CSV text.

use std::path::Path;

use crate::{Model, SimResult};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.csv`, or a path without an extension (`/dev/stdout`).
    Csv,
    /// `.mat`: the Dymola/OpenModelica MAT v4 result layout ([`crate::mat`]).
    Mat,
}

impl Format {
    /// The format `path` names, or why it cannot be written.
    pub fn of(path: &Path) -> Result<Format, String> {
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            None | Some("csv") => Ok(Format::Csv),
            Some("mat") => Ok(Format::Mat),
            Some(other) => Err(format!(
                "cannot write `{}`: unknown result format `.{other}`; write `.csv` or `.mat`",
                path.display()
            )),
        }
    }
}

/// Writes `result` of `model` to `path` in the format its extension names.
pub fn write(result: &SimResult, model: &Model, path: &Path) -> Result<(), String> {
    let written = match Format::of(path)? {
        Format::Csv => crate::csv::write(result, path),
        Format::Mat => crate::mat::write(result, model, path),
    };
    written.map_err(|e| format!("cannot write `{}`: {e}", path.display()))
}
