//! Results as a MAT v4 file in the layout Dymola and OpenModelica write (`Atrajectory`
//! 1.1, `binTrans`), so that their plotters, DyMat and `scipy.io.loadmat` read an ehac
//! run as one of theirs.
//!
//! Six matrices, each a MAT v4 header, its name and its data in column-major order:
//! - `Aclass`: the rows `Atrajectory`, `1.1`, an empty one, `binTrans`;
//! - `name`, `description`: one column per signal (`binTrans` stores them transposed),
//!   padded with blanks; `time` first, then the outputs, then the parameters; a
//!   description is the signal's unit in brackets, as the Modelica tools write it;
//! - `dataInfo`: per signal, the data matrix (0 for the abscissa, 1 for constants, 2 for
//!   trajectories), the row in it, linear interpolation, and whether the value holds
//!   outside the time range (parameters) or is undefined there (trajectories);
//! - `data_1`: time and the parameters at the start and the end of the run;
//! - `data_2`: time and the outputs, one column per output time (events repeat a time).

use std::io::{self, Write};
use std::path::Path;

use crate::{Model, SimResult};

/// MAT v4 type codes (`MOPT` with M = 0, little-endian IEEE): doubles, int32, text.
const DOUBLE: i32 = 0;
const INT32: i32 = 20;
const TEXT: i32 = 51;

/// One signal of `data_1`: a parameter's name, unit and value.
struct Constant {
    name: String,
    unit: String,
    value: f64,
}

/// Writes `result` with the model's current parameter values (through
/// [`crate::files::write_with`]: atomically for a regular file).
pub fn write(result: &SimResult, model: &Model, path: &Path) -> io::Result<()> {
    let values = model.parameter_values();
    let constants: Vec<Constant> = model
        .compiled()
        .params
        .iter()
        .zip(values)
        .map(|(p, value)| Constant {
            name: p.name.clone(),
            unit: p.dim.to_string(),
            value,
        })
        .collect();
    crate::files::write_with(path, |out| encode(result, &constants, out))
}

fn encode(result: &SimResult, constants: &[Constant], out: &mut dyn Write) -> io::Result<()> {
    let outputs = result.names.iter().zip(&result.units);
    let signals: Vec<(&str, &str)> = std::iter::once(("time", "s"))
        .chain(outputs.map(|(n, u)| (n.as_str(), u.as_str())))
        .chain(constants.iter().map(|c| (c.name.as_str(), c.unit.as_str())))
        .collect();
    text(out, "Aclass", &["Atrajectory", "1.1", "", "binTrans"], false)?;
    let names: Vec<&str> = signals.iter().map(|s| s.0).collect();
    text(out, "name", &names, true)?;
    let descriptions: Vec<String> = signals.iter().map(|s| description(s.1)).collect();
    let descriptions: Vec<&str> = descriptions.iter().map(String::as_str).collect();
    text(out, "description", &descriptions, true)?;

    let trajectories = result.names.len();
    let mut info = vec![0, 1, 0, -1];
    for k in 0..trajectories {
        info.extend([2, k as i32 + 2, 0, -1]);
    }
    for k in 0..constants.len() {
        info.extend([1, k as i32 + 2, 0, 0]);
    }
    header(out, "dataInfo", INT32, 4, signals.len())?;
    info.iter().try_for_each(|v| out.write_all(&v.to_le_bytes()))?;

    let t0 = result.time.first().copied().unwrap_or(0.0);
    let t1 = result.time.last().copied().unwrap_or(t0);
    header(out, "data_1", DOUBLE, constants.len() + 1, 2)?;
    for t in [t0, t1] {
        doubles(out, std::iter::once(t).chain(constants.iter().map(|c| c.value)))?;
    }
    header(out, "data_2", DOUBLE, trajectories + 1, result.time.len())?;
    for (t, row) in result.time.iter().zip(&result.rows) {
        doubles(out, std::iter::once(*t).chain(row.iter().copied()))?;
    }
    Ok(())
}

/// `[V]`, or nothing for a dimensionless signal.
fn description(unit: &str) -> String {
    match unit {
        "" | "1" => String::new(),
        unit => format!("[{unit}]"),
    }
}

fn header(out: &mut dyn Write, name: &str, kind: i32, rows: usize, cols: usize) -> io::Result<()> {
    let too_large = |n: usize| {
        i32::try_from(n).map_err(|_| io::Error::other(format!("`{name}` has too many rows or columns for MAT v4")))
    };
    let fields = [kind, too_large(rows)?, too_large(cols)?, 0, name.len() as i32 + 1];
    fields.iter().try_for_each(|v| out.write_all(&v.to_le_bytes()))?;
    out.write_all(name.as_bytes())?;
    out.write_all(&[0])
}

fn doubles(out: &mut dyn Write, values: impl Iterator<Item = f64>) -> io::Result<()> {
    values.into_iter().try_for_each(|v| out.write_all(&v.to_le_bytes()))
}

/// A text matrix of blank-padded strings: one string per row, or per column when
/// `transposed` (the `binTrans` layout of `name` and `description`).
fn text(out: &mut dyn Write, name: &str, strings: &[&str], transposed: bool) -> io::Result<()> {
    let width = strings.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
    let padded = |s: &str| {
        s.bytes()
            .chain(std::iter::repeat(b' '))
            .take(width)
            .collect::<Vec<u8>>()
    };
    let strings: Vec<Vec<u8>> = strings.iter().map(|s| padded(s)).collect();
    // Column-major: with one string per column its characters are contiguous.
    let bytes: Vec<u8> = if transposed {
        header(out, name, TEXT, width, strings.len())?;
        strings.concat()
    } else {
        header(out, name, TEXT, strings.len(), width)?;
        (0..width).flat_map(|c| strings.iter().map(move |s| s[c])).collect()
    };
    out.write_all(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The matrices of a file: name, type, rows, columns and the raw data.
    fn matrices(mut bytes: &[u8]) -> Vec<(String, i32, usize, usize, Vec<u8>)> {
        let mut found = Vec::new();
        while !bytes.is_empty() {
            let field = |k: usize| i32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap());
            let (kind, rows, cols, namelen) = (field(0), field(1) as usize, field(2) as usize, field(4) as usize);
            let name = String::from_utf8(bytes[20..20 + namelen - 1].to_vec()).unwrap();
            let size = match kind {
                DOUBLE => 8,
                INT32 => 4,
                _ => 1,
            };
            let start = 20 + namelen;
            let end = start + rows * cols * size;
            found.push((name, kind, rows, cols, bytes[start..end].to_vec()));
            bytes = &bytes[end..];
        }
        found
    }

    fn as_f64(data: &[u8]) -> Vec<f64> {
        data.chunks(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    #[test]
    fn layout_of_a_result_with_parameters() {
        let result = SimResult {
            names: vec!["c.v".into(), "r.i".into()],
            units: vec!["V".into(), "A".into()],
            time: vec![0.0, 0.5, 0.5, 1.0],
            rows: vec![vec![0.0, 1.0], vec![0.25, 0.5], vec![0.3, 0.4], vec![0.75, 0.125]],
            stats: Default::default(),
            events: 1,
            terminated: None,
        };
        let constants = [Constant {
            name: "r.R".into(),
            unit: "Ohm".into(),
            value: 1e3,
        }];
        let mut bytes = Vec::new();
        encode(&result, &constants, &mut bytes).unwrap();
        let m = matrices(&bytes);
        let names: Vec<&str> = m.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(names, ["Aclass", "name", "description", "dataInfo", "data_1", "data_2"]);

        let (_, kind, rows, cols, aclass) = &m[0];
        assert_eq!((*kind, *rows, *cols), (TEXT, 4, 11));
        let row = |r: usize| (0..11).map(|c| aclass[c * 4 + r] as char).collect::<String>();
        assert_eq!([row(0), row(1), row(3)], ["Atrajectory", "1.1        ", "binTrans   "]);

        let (_, kind, rows, cols, name) = &m[1];
        assert_eq!((*kind, *rows, *cols), (TEXT, 4, 4));
        assert_eq!(name.as_slice(), b"timec.v r.i r.R ");
        assert_eq!(m[2].4.as_slice(), b"[s]  [V]  [A]  [Ohm]");

        let (_, kind, rows, cols, info) = &m[3];
        assert_eq!((*kind, *rows, *cols), (INT32, 4, 4));
        let info: Vec<i32> = info
            .chunks(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(info, [0, 1, 0, -1, 2, 2, 0, -1, 2, 3, 0, -1, 1, 2, 0, 0]);

        assert_eq!((m[4].2, m[4].3), (2, 2));
        assert_eq!(as_f64(&m[4].4), [0.0, 1e3, 1.0, 1e3]);
        assert_eq!((m[5].2, m[5].3), (3, 4));
        let data_2 = as_f64(&m[5].4);
        assert_eq!(data_2[3..9], [0.5, 0.25, 0.5, 0.5, 0.3, 0.4]);
        assert_eq!(data_2.len(), 12);
    }

    #[test]
    fn dimensionless_signals_have_an_empty_description() {
        assert_eq!(description("1"), "");
        assert_eq!(description("m/s^2"), "[m/s^2]");
    }
}
