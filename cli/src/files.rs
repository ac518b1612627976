//! Reading inputs and writing outputs, the one place that decides how: an input is
//! read only from a regular file (or a pipe) and only up to a size limit, so
//! `/dev/zero` or an endless stream is refused instead of filling memory; an output
//! replaces a regular file atomically (a temporary file beside it, renamed), and is
//! written through to what is not a regular file (`/dev/null`, a FIFO), which a
//! rename would replace by a file. A symbolic link is followed: its target is
//! replaced, the link stays.

use std::fs::{File, Metadata, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

/// The largest input read, in bytes; `EHAC_MAX_INPUT_BYTES` overrides it. A model
/// of a million components is a few hundred megabytes of text at most.
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// Environment variable that overrides [`MAX_INPUT_BYTES`].
pub const MAX_INPUT_VAR: &str = "EHAC_MAX_INPUT_BYTES";

fn max_input() -> u64 {
    std::env::var(MAX_INPUT_VAR)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(MAX_INPUT_BYTES)
}

/// What a file is, in words, for a refusal.
fn kind(meta: &Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_fifo() {
            return "a pipe";
        }
    }
    if meta.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

fn is_fifo(meta: &Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        meta.file_type().is_fifo()
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        false
    }
}

/// The text of an input file: a regular file or a pipe (`<(...)`), at most
/// [`MAX_INPUT_BYTES`], UTF-8, a leading byte-order mark dropped.
pub fn read_text(path: &Path) -> io::Result<String> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() && !is_fifo(&meta) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("it is {}, not a regular file", kind(&meta)),
        ));
    }
    let limit = max_input();
    if meta.is_file() && meta.len() > limit {
        return Err(too_large(meta.len(), limit));
    }
    let mut bytes = Vec::new();
    File::open(path)?.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64, limit));
    }
    let mut text = String::from_utf8(bytes)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text ({e})")))?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

fn too_large(len: u64, limit: u64) -> io::Error {
    let shown = if len > limit {
        format!("more than {limit}")
    } else {
        len.to_string()
    };
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{shown} bytes, past the limit of {limit} bytes (set {MAX_INPUT_VAR} to raise it)"),
    )
}

/// Writes an output through `fill`: atomically for a regular file (or a new one),
/// straight into anything else. A failed write leaves no temporary file behind.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.is_dir() => Err(io::Error::new(io::ErrorKind::InvalidInput, "it is a directory")),
        Ok(meta) if !meta.is_file() => {
            let mut out = io::BufWriter::new(OpenOptions::new().write(true).open(path)?);
            fill(&mut out)?;
            out.flush()
        }
        Ok(_) => replace(&std::fs::canonicalize(path)?, fill),
        Err(e) if e.kind() == io::ErrorKind::NotFound => replace(path, fill),
        Err(e) => Err(e),
    }
}

/// Writes `bytes` as [`write_with`] does.
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |out| out.write_all(bytes))
}

/// Writes a temporary file beside `path` and renames it over `path`.
fn replace(path: &Path, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let tmp = temporary(path);
    let written = (|| {
        let mut out = io::BufWriter::new(File::create(&tmp)?);
        fill(&mut out)?;
        out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn temporary(path: &Path) -> PathBuf {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default();
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::FileTypeExt;

    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ehac-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn devices_are_refused_as_inputs_and_written_through_as_outputs() {
        let e = read_text(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.to_string(), "it is a character device, not a regular file");
        write(Path::new("/dev/null"), b"x").unwrap();
        assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
        let full = write(Path::new("/dev/full"), b"x").unwrap_err();
        assert_eq!(full.raw_os_error(), Some(28), "{full}");
    }

    #[test]
    fn a_symlink_keeps_pointing_at_its_replaced_target() {
        let dir = scratch("link");
        std::fs::write(dir.join("target.csv"), "old").unwrap();
        std::os::unix::fs::symlink("target.csv", dir.join("link.csv")).unwrap();
        write(&dir.join("link.csv"), b"new").unwrap();
        assert!(std::fs::symlink_metadata(dir.join("link.csv"))
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(dir.join("target.csv")).unwrap(), "new");
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["link.csv", "target.csv"]);
    }

    #[test]
    fn a_fifo_is_written_through_and_read_as_a_pipe() {
        let dir = scratch("fifo");
        let fifo = dir.join("out.csv");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.is_ok_and(|s| s.success()), "mkfifo");
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        write(&fifo, b"time [s]\n0\n").unwrap();
        assert_eq!(reader.join().unwrap(), "time [s]\n0\n");
        assert!(
            std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(),
            "still a FIFO"
        );
        // And read back through `read_text`, as `--params <(...)` is.
        let writer = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::write(fifo, "r.R = 2").unwrap())
        };
        assert_eq!(read_text(&fifo).unwrap(), "r.R = 2");
        writer.join().unwrap();
    }

    #[test]
    fn a_byte_order_mark_is_dropped_and_a_directory_refused() {
        let dir = scratch("bom");
        std::fs::write(dir.join("p.txt"), "\u{feff}r.R = 2").unwrap();
        assert_eq!(read_text(&dir.join("p.txt")).unwrap(), "r.R = 2");
        assert_eq!(
            read_text(&dir).unwrap_err().to_string(),
            "it is a directory, not a regular file"
        );
        assert_eq!(write(&dir, b"x").unwrap_err().to_string(), "it is a directory");
    }
}
