//! Writing results as CSV (through [`crate::files::write_with`]: atomically for a
//! regular file, so an interrupted run never leaves a truncated file that looks
//! finished).

use std::io::Write;
use std::path::Path;

use crate::SimResult;

pub fn write(result: &SimResult, path: &Path) -> std::io::Result<()> {
    crate::files::write_with(path, |out| write_to(result, out))
}

fn write_to(result: &SimResult, out: &mut dyn Write) -> std::io::Result<()> {
    write!(out, "time [s]")?;
    for (name, unit) in result.names.iter().zip(&result.units) {
        write!(out, ",{name} [{unit}]")?;
    }
    writeln!(out)?;
    for (t, row) in result.time.iter().zip(&result.rows) {
        write!(out, "{t:e}")?;
        for v in row {
            write!(out, ",{v:e}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}
