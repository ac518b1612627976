//! The standard library as a whole: every file parses, every component has a doc
//! string, every component flattens in a harness (its inputs driven, its nodes
//! open), and every component is exercised by some end-to-end test.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use ehac::CompileOptions;
use ehac_dsl::ast::{ComponentDecl, ComponentKind, Direction, Element, Item};
use ehac_dsl::FileId;

/// Bases that only exist to be extended: they leave equations to the components
/// built on them, so they do not balance on their own.
const PARTIAL: &[&str] = &[
    "OnePort",
    "SignalSource",
    "SISO",
    "SI2SO",
    "RotationalCompliant",
    "TranslationalCompliant",
    "HydraulicTwoPort",
];

/// Every component declared in the standard library, by name.
fn components() -> BTreeMap<String, ComponentDecl> {
    let mut out = BTreeMap::new();
    for (path, text) in ehac_stdlib::files() {
        let file = ehac_dsl::parse_file(FileId(0), text).unwrap_or_else(|d| panic!("std/{path} does not parse: {d:?}"));
        for item in file.items {
            if let Item::Component(c) = item {
                assert_eq!(
                    c.kind,
                    ComponentKind::Component,
                    "std/{path}: `{}` is a model; the library holds components",
                    c.name.name
                );
                let name = c.name.name.clone();
                assert!(out.insert(name.clone(), c).is_none(), "`{name}` is declared twice");
            }
        }
    }
    out
}

/// The inputs and the parameters without a value of `name`, through its `extends` chain.
fn interface(
    all: &BTreeMap<String, ComponentDecl>,
    name: &str,
    inputs: &mut Vec<String>,
    required: &mut BTreeSet<String>,
) {
    let decl = &all[name];
    for ext in &decl.extends {
        interface(all, &ext.base.name, inputs, required);
        for m in &ext.modifiers {
            required.remove(&m.target.dotted());
        }
    }
    for element in &decl.elements {
        match element {
            Element::Port(p) if p.direction == Direction::Input => inputs.push(p.name.name.clone()),
            Element::Parameter(p) if p.default.is_none() => {
                required.insert(p.name.name.clone());
            }
            Element::Parameter(p) => {
                required.remove(&p.name.name);
            }
            _ => {}
        }
    }
}

#[test]
fn every_component_has_a_doc_string() {
    for (name, c) in components() {
        let doc = c.doc.unwrap_or_default();
        assert!(
            doc.len() >= 10,
            "`{name}` needs a doc string stating what it does and its sign convention"
        );
    }
}

#[test]
fn partial_bases_are_extended() {
    let all = components();
    for base in PARTIAL {
        assert!(all.contains_key(*base), "partial base `{base}` is not in the library");
        assert!(
            all.values().any(|c| c.extends.iter().any(|e| e.base.name == *base)),
            "partial base `{base}` is extended by nothing"
        );
    }
}

#[test]
fn every_component_flattens_in_a_harness() {
    // Each component alone in a model: its inputs driven by constants, parameters
    // without a default given 1, its nodes left open (no flow). Flattening resolves
    // every name, checks every unit and the equation count.
    let all = components();
    let dir = std::env::temp_dir().join(format!("ehac-lib-harness-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary directory");
    let mut failures = Vec::new();
    for name in all.keys().filter(|n| !PARTIAL.contains(&n.as_str())) {
        let (mut inputs, mut required) = (Vec::new(), BTreeSet::new());
        interface(&all, name, &mut inputs, &mut required);
        let mods: Vec<String> = required.iter().map(|p| format!("{p} = 1")).collect();
        let mut text = format!("model Harness\n  dut = {name}({})\n", mods.join(", "));
        for u in &inputs {
            text += &format!("  source_{u} = Constant(k = 0)\n");
        }
        if !inputs.is_empty() {
            text += "connections\n";
            for u in &inputs {
                text += &format!("  connect(source_{u}.y, dut.{u})\n");
            }
        }
        text += "end\n";
        let path: PathBuf = dir.join(format!("{name}.eham"));
        std::fs::write(&path, &text).expect("write harness");
        if let Err(e) = ehac::flatten_file(&path, &CompileOptions::default()) {
            failures.push(format!("{name}:\n{text}{}", e.render()));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "components that do not flatten:\n{}",
        failures.join("\n")
    );
}

#[test]
fn partial_bases_do_not_balance_alone() {
    // The other side of the harness test: a partial base on its own is
    // under-determined, which is why it is listed as partial.
    for base in PARTIAL {
        let text = format!("model Harness\n  dut = {base}()\nend\n");
        let e = match ehac::Model::compile_str("harness.eham", &text, &CompileOptions::default()) {
            Ok(_) => panic!("partial base `{base}` compiles on its own; remove it from PARTIAL"),
            Err(e) => e,
        };
        assert!(
            e.codes().contains(&"E0401"),
            "`{base}` fails for another reason:\n{}",
            e.render()
        );
    }
}

#[test]
fn every_component_is_exercised_by_a_test() {
    // Some test model instantiates each non-partial component (`name = Component(`),
    // in a test file or in the models the tests share (`tests/src`).
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut text = String::new();
    for dir in ["tests", "src"] {
        for entry in std::fs::read_dir(root.join(dir)).expect("test sources") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "rs") {
                text += &std::fs::read_to_string(&path).expect("test source");
            }
        }
    }
    let missing: Vec<String> = components()
        .into_keys()
        .filter(|n| !PARTIAL.contains(&n.as_str()))
        .filter(|n| !text.contains(&format!(" = {n}(")))
        .collect();
    assert!(missing.is_empty(), "no test instantiates {}", missing.join(", "));
}
