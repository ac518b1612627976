//! FMU export without an FMI client (FMPy checks the FMUs themselves, in
//! `python/tests/test_fmu.py`): the variables' causality and variability follow
//! what a run can change, and `modelDescription.xml` in the archive says so.

use ehac::fmu::{self, Kind};
use ehac_tests::sampled_pid::PID;

/// The variability of parameter `name` in the FMU's layout.
fn kind(model: &ehac::Model, name: &str) -> Kind {
    fmu::layout(model)
        .into_iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no FMU variable `{name}`"))
        .kind
}

#[test]
fn a_clock_period_is_fixed_gains_are_tunable_and_outputs_come_first() {
    let model = ehac_tests::compile(PID);
    let variables = fmu::layout(&model);
    let outputs = model.compiled().outputs.len();
    assert!(variables[..outputs]
        .iter()
        .all(|v| matches!(v.kind, Kind::Output { .. })));
    assert!(matches!(kind(&model, "pid.Ts"), Kind::Parameter { tunable: false, .. }));
    for name in ["pid.Kp", "pid.Ki", "T", "ref.value"] {
        assert!(
            matches!(
                kind(&model, name),
                Kind::Parameter {
                    tunable: true,
                    derived: false,
                    ..
                }
            ),
            "{name}: {:?}",
            kind(&model, name)
        );
    }
    // The PID's held output changes only at its clock's ticks.
    assert!(matches!(kind(&model, "pid.u"), Kind::Output { discrete: true, .. }));
    assert!(matches!(kind(&model, "x"), Kind::Output { discrete: false, .. }));
}

#[test]
fn the_archive_holds_the_description_sources_and_runtime() {
    let dir = std::env::temp_dir().join(format!("ehac-fmu-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let model_path = dir.join("pid.eham");
    std::fs::write(&model_path, PID).expect("the model file");
    let runtime = dir.join("runtime.so");
    std::fs::write(&runtime, b"\x7fELF stand-in for the runtime").expect("a runtime stand-in");
    let out = dir.join("pid.fmu");
    let exported = fmu::export(&model_path, &Default::default(), None, &runtime, &out)
        .unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(exported.identifier, "SampledPID");
    let bytes = std::fs::read(&out).expect("the FMU");
    assert_eq!(&bytes[..4], b"PK\x03\x04");
    // Entries are stored, so their text is in the archive as written.
    let text = String::from_utf8_lossy(&bytes);
    for needle in [
        "modelDescription.xml",
        "resources/model/pid.eham",
        "resources/ehac-fmu.txt",
        "binaries/linux64/SampledPID.so",
        "\x7fELF stand-in for the runtime",
        r#"name="pid.Ts" valueReference="#,
        &format!(r#"guid="{}""#, exported.guid),
    ] {
        assert!(text.contains(needle), "the FMU lacks `{needle}`");
    }
    let ts = text.find(r#"name="pid.Ts""#).expect("pid.Ts");
    let line = &text[ts..ts + text[ts..].find('\n').expect("a line")];
    assert!(
        line.contains(r#"causality="parameter" variability="fixed""#) && line.contains(r#"start="0.0005""#),
        "{line}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_runtime_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("ehac-fmu-missing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let model_path = dir.join("pid.eham");
    std::fs::write(&model_path, PID).expect("the model file");
    let runtime = dir.join("no-such-runtime.so");
    let e = fmu::export(&model_path, &Default::default(), None, &runtime, &dir.join("x.fmu"))
        .err()
        .expect("no runtime, no FMU");
    assert!(e.render().contains("cannot read the FMU runtime"), "{}", e.render());
    assert!(!dir.join("x.fmu").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
