//! FMI 2.0 export, Co-Simulation and (for a model with an ODE form) Model
//! Exchange. An FMU holds the model's sources (the file, the
//! `lib` directory beside it, the `--lib` directories, the tables they read) and a
//! parameter file in `resources/`, `modelDescription.xml`, and the runtime
//! (`ehac-fmi`, a shared library with every `fmi2*` function) as
//! `binaries/linux64/<id>.so`. The runtime compiles the sources at
//! `fmi2Instantiate`: ehac compiles a model in milliseconds, and native code
//! generated on the host needs no cross-compilation or code-generation step at
//! export. This module is shared by the exporter and the runtime, so both assign
//! value references the same way ([`layout`]).

mod description;
mod zip;

use std::path::{Path, PathBuf};

use ehac_dsl::ast::{Element, Item, TableData};
use ehac_dsl::units::Dim;

use crate::{files, CompileOptions, Model};

/// The file in `resources/` that tells the runtime what to compile.
pub const MANIFEST: &str = "ehac-fmu.txt";

/// What the runtime reads from [`MANIFEST`]: paths are relative to `resources/`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Manifest {
    pub model: String,
    pub file: String,
    pub libraries: Vec<String>,
    pub params: Option<String>,
    pub guid: String,
}

impl Manifest {
    pub fn to_text(&self) -> String {
        let mut s = format!("model = {}\nfile = {}\nguid = {}\n", self.model, self.file, self.guid);
        for l in &self.libraries {
            s += &format!("library = {l}\n");
        }
        if let Some(p) = &self.params {
            s += &format!("params = {p}\n");
        }
        s
    }

    pub fn parse(text: &str) -> Result<Manifest, String> {
        let mut m = Manifest::default();
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let (key, value) = line
                .split_once('=')
                .ok_or_else(|| format!("bad line `{line}` in {MANIFEST}"))?;
            let value = value.trim().to_string();
            match key.trim() {
                "model" => m.model = value,
                "file" => m.file = value,
                "guid" => m.guid = value,
                "library" => m.libraries.push(value),
                "params" => m.params = Some(value),
                other => return Err(format!("unknown key `{other}` in {MANIFEST}")),
            }
        }
        Ok(m)
    }

    /// Compiles the model the manifest names from `resources` and applies its
    /// parameter file.
    pub fn load(&self, resources: &Path) -> Result<Model, crate::Error> {
        let options = CompileOptions {
            libraries: self.libraries.iter().map(|l| resources.join(l)).collect(),
            model: Some(self.model.clone()),
            interpreter: false,
            ..CompileOptions::default()
        };
        let mut model = Model::compile_file(&resources.join(&self.file), &options)?;
        if let Some(p) = &self.params {
            model.set_file(&resources.join(p))?;
        }
        Ok(model)
    }
}

/// What an FMU variable is in the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// Output `index` of the compiled model (every recorded variable); `discrete`
    /// for a variable that changes only at events.
    Output { index: usize, discrete: bool },
    /// Parameter `index`: `derived` when computed from others (FMI's
    /// `calculatedParameter`), `tunable` when it can change between steps,
    /// `structural` when it cannot change without a new compile.
    Parameter {
        index: usize,
        derived: bool,
        tunable: bool,
        structural: bool,
    },
    /// State `index` of the model's ODE form (a differential column that is no
    /// output of its own), for Model Exchange.
    State { index: usize },
    /// The derivative of state `index`, whose variable is `state` (a position in
    /// the layout).
    Derivative { index: usize, state: usize },
}

/// One scalar variable of the FMU; its value reference is its position.
#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    pub kind: Kind,
    pub dim: Dim,
}

/// The FMU's variables: the model's outputs first, then its parameters, each
/// with its position as value reference; for a model with an ODE form (Model
/// Exchange), then its states that are no outputs and their derivatives.
pub fn layout(model: &Model) -> Vec<Variable> {
    let mut variables = causal(model);
    if model.solvers().is_err() {
        return variables;
    }
    let compiled = model.compiled();
    let states: Vec<usize> = (0..compiled.size()).filter(|&c| compiled.differential[c]).collect();
    let mut positions = Vec::with_capacity(states.len());
    for (index, &c) in states.iter().enumerate() {
        let name = &compiled.column_names[c];
        let position = match variables.iter().position(|v| &v.name == name) {
            Some(k) => k,
            None => {
                variables.push(Variable {
                    name: name.clone(),
                    kind: Kind::State { index },
                    dim: Dim::NONE,
                });
                variables.len() - 1
            }
        };
        positions.push(position);
    }
    for (index, &state) in positions.iter().enumerate() {
        let dim = variables[state].dim.div(Dim([0, 0, 1, 0, 0, 0, 0]));
        variables.push(Variable {
            name: format!("der({})", variables[state].name),
            kind: Kind::Derivative { index, state },
            dim,
        });
    }
    variables
}

/// The states of the model's ODE form in the layout, in order: their positions.
pub fn state_positions(variables: &[Variable]) -> Vec<usize> {
    variables
        .iter()
        .filter_map(|v| match v.kind {
            Kind::Derivative { state, .. } => Some(state),
            _ => None,
        })
        .collect()
}

/// The outputs and parameters.
fn causal(model: &Model) -> Vec<Variable> {
    let compiled = model.compiled();
    let tunable = ehac_runtime::params::tunable(compiled);
    let outputs = compiled.outputs.iter().enumerate().map(|(index, o)| Variable {
        name: o.name.clone(),
        kind: Kind::Output {
            index,
            discrete: compiled.discrete.iter().any(|(d, _)| *d == o.name),
        },
        dim: o.dim,
    });
    let params = compiled.params.iter().enumerate().map(|(index, p)| Variable {
        name: p.name.clone(),
        kind: Kind::Parameter {
            index,
            derived: !model.is_overridden(index) && compiled.pool.as_const(p.default).is_none(),
            tunable: tunable[index],
            structural: p.structural,
        },
        dim: p.dim,
    });
    outputs.chain(params).collect()
}

/// The C identifier an FMU's binary and functions are named by.
pub fn identifier(model_name: &str) -> String {
    let mut id: String = model_name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !id.starts_with(|c: char| c.is_ascii_alphabetic()) {
        id.insert(0, 'm');
    }
    id
}

/// Where the FMU runtime is looked for: `EHAC_FMI_RUNTIME`, else beside the
/// running executable (where `cargo build -p ehac-fmi` puts it).
pub const RUNTIME_VAR: &str = "EHAC_FMI_RUNTIME";

pub fn runtime_library() -> Result<PathBuf, String> {
    if let Some(path) = std::env::var_os(RUNTIME_VAR) {
        return Ok(PathBuf::from(path));
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate the ehac executable: {e}"))?;
    let beside = exe.with_file_name("libehac_fmi.so");
    if beside.is_file() {
        return Ok(beside);
    }
    Err(format!(
        "the FMU runtime `{}` is missing: build it with `cargo build --release -p ehac-fmi`, or set {RUNTIME_VAR} to its path",
        beside.display()
    ))
}

/// What [`export`] wrote.
pub struct Exported {
    pub identifier: String,
    pub guid: String,
    pub variables: usize,
    /// Why the FMU has no Model Exchange interface (the model has no ODE form).
    pub co_simulation_only: Option<String>,
}

/// Writes the Co-Simulation FMU of the model in `path` (with `options` and the
/// parameter file `params`) to `out`, with the runtime library `runtime`.
pub fn export(
    path: &Path,
    options: &CompileOptions,
    params: Option<&Path>,
    runtime: &Path,
    out: &Path,
) -> Result<Exported, crate::Error> {
    let mut model = Model::compile_file(path, options)?;
    if let Some(p) = params {
        model.set_file(p)?;
    }
    let fail = |m: String| model.message(m);
    let mut entries = sources(path, options).map_err(fail)?;
    let name = model.compiled().name.clone();
    let mut manifest = Manifest {
        model: name.clone(),
        file: format!("model/{}", file_name(path)),
        libraries: (0..options.libraries.len()).map(|k| format!("libs/{k}")).collect(),
        params: params.map(|_| "parameters.params".to_string()),
        guid: String::new(),
    };
    if let Some(p) = params {
        let text = files::read_text(p).map_err(|e| fail(format!("cannot read `{}`: {e}", p.display())))?;
        entries.push(("resources/parameters.params".into(), text.into_bytes()));
    }
    manifest.guid = guid(&name, &entries);
    entries.push((format!("resources/{MANIFEST}"), manifest.to_text().into_bytes()));
    let id = identifier(&name);
    let binary = std::fs::read(runtime)
        .map_err(|e| fail(format!("cannot read the FMU runtime `{}`: {e}", runtime.display())))?;
    entries.push((format!("binaries/linux64/{id}.so"), binary));
    let variables = layout(&model);
    let xml = description::write(&model, &variables, &id, &manifest.guid);
    entries.insert(0, ("modelDescription.xml".into(), xml.into_bytes()));
    let bytes = zip::archive(&entries).map_err(fail)?;
    files::write(out, &bytes).map_err(|e| fail(format!("cannot write `{}`: {e}", out.display())))?;
    Ok(Exported {
        identifier: id,
        guid: manifest.guid,
        variables: variables.len(),
        co_simulation_only: model.solvers().err(),
    })
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or("model.eham".into(), |n| n.to_string_lossy().into_owned())
}

/// The sources the model compiles from, as FMU entries: the file, the tables it
/// reads, the `lib` directory beside it and each `--lib` directory, whole.
fn sources(path: &Path, options: &CompileOptions) -> Result<Vec<(String, Vec<u8>)>, String> {
    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("cannot read `{}`: {e}", p.display()));
    let text = files::read_text(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut entries = vec![(
        format!("resources/model/{}", file_name(path)),
        text.clone().into_bytes(),
    )];
    let mut map = ehac_dsl::SourceMap::new();
    let id = map.add(path, text.clone());
    if let Ok(file) = ehac_dsl::parse_file(id, &text) {
        for item in &file.items {
            let Item::Component(c) = item else { continue };
            for element in &c.elements {
                let Element::Table(t) = element else { continue };
                if let TableData::File { path: table, .. } = &t.data {
                    if Path::new(table).is_absolute() || table.split(['/', '\\']).any(|p| p == "..") {
                        return Err(format!("the table file `{table}` is outside the model's directory: an FMU takes tables beside the model"));
                    }
                    entries.push((format!("resources/model/{table}"), read(&dir.join(table))?));
                }
            }
        }
    }
    let beside = dir.join("lib");
    if beside.is_dir() && !options.libraries.contains(&beside) {
        directory(&beside, "resources/model/lib", &mut entries)?;
    }
    for (k, lib) in options.libraries.iter().enumerate() {
        directory(lib, &format!("resources/libs/{k}"), &mut entries)?;
    }
    Ok(entries)
}

/// Every regular file under `dir`, in name order, as entries under `prefix`.
fn directory(dir: &Path, prefix: &str, entries: &mut Vec<(String, Vec<u8>)>) -> Result<(), String> {
    let cannot = |e: std::io::Error| format!("cannot read library directory `{}`: {e}", dir.display());
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .map_err(cannot)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(cannot)?;
    names.sort_by_key(|e| e.file_name());
    for entry in names {
        let path = entry.path();
        let name = format!("{prefix}/{}", entry.file_name().to_string_lossy());
        if path.is_dir() {
            directory(&path, &name, entries)?;
        } else if path.is_file() {
            let bytes = std::fs::read(&path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
            entries.push((name, bytes));
        }
    }
    Ok(())
}

/// A GUID from the model's name and sources (FNV-1a, two 64-bit lanes): the same
/// sources give the same GUID, any change another.
fn guid(name: &str, entries: &[(String, Vec<u8>)]) -> String {
    let mut lanes = [0xcbf2_9ce4_8422_2325u64, 0x6c62_272e_07bb_0142u64];
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            for lane in &mut lanes {
                *lane = (*lane ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
            lanes[1] = lanes[1].rotate_left(5);
        }
    };
    feed(name.as_bytes());
    for (path, data) in entries {
        feed(path.as_bytes());
        feed(&(data.len() as u64).to_le_bytes());
        feed(data);
    }
    let h = format!("{:016x}{:016x}", lanes[0], lanes[1]);
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_manifest_reads_back_what_it_wrote() {
        let m = Manifest {
            model: "EHAInertia".into(),
            file: "model/inertia.eham".into(),
            libraries: vec!["libs/0".into()],
            params: Some("parameters.params".into()),
            guid: "{0-1-2-3-4}".into(),
        };
        assert_eq!(Manifest::parse(&m.to_text()), Ok(m));
    }

    #[test]
    fn guids_follow_the_sources() {
        let a = guid("M", &[("x".into(), b"model M end".to_vec())]);
        let b = guid("M", &[("x".into(), b"model M  end".to_vec())]);
        assert_ne!(a, b);
        assert_eq!(a, guid("M", &[("x".into(), b"model M end".to_vec())]));
        assert_eq!(a.len(), 38, "{a}");
    }
}
