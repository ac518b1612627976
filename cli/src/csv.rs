//! Writing results as CSV, atomically: to a temporary file beside the target, then
//! renamed, so an interrupted run never leaves a truncated file that looks finished.

use std::io::Write;
use std::path::Path;

use crate::SimResult;

pub fn write(result: &SimResult, path: &Path) -> std::io::Result<()> {
    write_atomically(path, |out| write_rows(result, out))
}

/// Runs `body` on a buffered temporary file beside `path`, syncs it and renames it to
/// `path`; on any failure the temporary file is removed and `path` is untouched.
pub(crate) fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("results");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::File::create(&tmp)
        .and_then(|file| {
            let mut out = std::io::BufWriter::new(file);
            body(&mut out)?;
            out.into_inner().map_err(|e| e.into_error())?.sync_all()
        })
        .and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn write_rows(result: &SimResult, out: &mut dyn Write) -> std::io::Result<()> {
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
