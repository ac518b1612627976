"""FMI 2.0 export checked by a real FMI client (FMPy): `ehac fmu` writes an FMU
that FMPy validates, whose simulation (Co-Simulation, and Model Exchange on the
model's ODE form with FMPy's integrator) agrees with `ehac run` on the same model,
whose parameters set through `start_values` take effect, and whose binary needs no
SUNDIALS or KLU installed (`ldd`)."""

import os
import pathlib
import subprocess
import zipfile

import fmpy
import fmpy.validation
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def binary() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("EHAC_BIN") or ROOT / "target/release/ehac")
    if not path.exists():
        pytest.fail(f"the ehac binary {path} is not built (cargo build --release -p ehac-cli -p ehac-fmi)")
    return path


def export(tmp_path, model, params=None, message=None) -> pathlib.Path:
    out = tmp_path / (pathlib.Path(model).stem + ".fmu")
    args = [str(binary()), "fmu", str(model), "-o", str(out)]
    if params:
        args += ["--params", str(params)]
    done = subprocess.run(args, check=True, capture_output=True, text=True)
    if message is not None:
        assert message in done.stdout, done.stdout
    return out


def ehac_run(tmp_path, model, signals, params=None):
    """`ehac run` of the model: its time column and the signals asked for."""
    out = tmp_path / "run.csv"
    args = [str(binary()), "run", str(model), "-o", str(out)]
    if params:
        args += ["--params", str(params)]
    subprocess.run(args, check=True, capture_output=True, text=True)
    header = out.read_text().splitlines()[0].split(",")
    names = [h.rsplit(" [", 1)[0] for h in header]
    data = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], {s: data[:, names.index(s)] for s in signals}


def at(time, values, t, side):
    """The value at `t`: of the first or the last of the rows at `t` (`side`
    "before" or "after" an event, which has a row for each), linear between rows
    otherwise."""
    rows = np.nonzero(np.abs(time - t) <= 1e-12 * max(1.0, abs(t)))[0]
    if len(rows):
        return values[rows[0] if side == "before" else rows[-1]]
    return np.interp(t, time, values)


def deviations(tmp_path, model, signals, params=None, fmi_type="CoSimulation", **options):
    """The largest deviation of each signal between FMPy's simulation of the FMU
    and `ehac run`, relative to the signal's peak, at FMPy's output times."""
    fmu = export(tmp_path, model, params)
    time, expected = ehac_run(tmp_path, model, signals, params)
    result = fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, output=signals, **options)
    worst = {}
    for s in signals:
        ft = result["time"]
        # FMPy records an event as two rows at its time, like `ehac run`.
        sides = ["before" if k + 1 < len(ft) and ft[k + 1] == ft[k] else "after" for k in range(len(ft))]
        ref = np.array([at(time, expected[s], t, side) for t, side in zip(ft, sides)])
        peak = max(np.max(np.abs(expected[s])), 1e-300)
        worst[s] = float(np.max(np.abs(result[s] - ref)) / peak)
    print(f"{pathlib.Path(model).name} ({fmi_type}): largest deviation / peak per signal: {worst}")
    return result, worst


def test_fmpy_validates_the_model_description(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/rc.eham")
    assert fmpy.validation.validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "2.0" and md.coSimulation is not None and md.modelExchange is not None
    # The capacitor voltage is the state; its derivative points at it.
    assert [(d.variable.name, d.variable.derivative.name) for d in md.derivatives] == [("der(c.v)", "c.v")]
    assert md.numberOfEventIndicators == 0
    variables = {v.name: v for v in md.modelVariables}
    r = variables["r.R"]
    assert (r.causality, r.variability, float(r.start), r.unit) == ("parameter", "tunable", 1e3, "Ohm")
    assert (variables["c.v"].causality, variables["c.v"].unit) == ("output", "V")
    assert {u.name for u in md.unitDefinitions} >= {"V", "Ohm", "A"}
    volt = next(u for u in md.unitDefinitions if u.name == "V").baseUnit
    assert (volt.kg, volt.m, volt.s, volt.A) == (1, 2, -3, -1)
    assert len(md.outputs) == sum(v.causality == "output" for v in md.modelVariables)
    assert md.defaultExperiment.stopTime == "0.01"


def test_a_clock_period_is_a_fixed_parameter(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/eha/inertia.eham", ROOT / "examples/eha/pid/inertia-itse.params")
    variables = {v.name: v for v in fmpy.read_model_description(str(fmu)).modelVariables}
    # The controller gains from the parameter file are the FMU's defaults, tunable.
    kp = variables["eha.cu.Kp"]
    assert (kp.variability, float(kp.start)) == ("tunable", 7827.556886)
    fixed = [v for v in variables.values() if v.causality == "parameter" and v.variability == "fixed"]
    assert fixed, "the sample period of the EHA's controllers is fixed at the start"


def test_rc_agrees_with_ehac_run(tmp_path):
    _, worst = deviations(tmp_path, ROOT / "examples/rc.eham", ["c.v", "r.i"])
    assert worst["c.v"] < 1e-6 and worst["r.i"] < 1e-6, worst


def test_pid_loop_agrees_with_ehac_run(tmp_path):
    _, worst = deviations(tmp_path, ROOT / "examples/pid_loop.eham", ["y", "u", "ua"])
    assert max(worst.values()) < 1e-4, worst


def test_eha_agrees_with_ehac_run(tmp_path):
    signals = ["load.s", "eha.cu.pid.u", "eha.em.w", "eha.pe.iq"]
    _, worst = deviations(
        tmp_path,
        ROOT / "examples/eha/inertia.eham",
        signals,
        params=ROOT / "examples/eha/pid/inertia-itse.params",
    )
    # The controllers tick at every output time, where `ehac run` stops its steps too.
    assert max(worst.values()) < 1e-6, worst


def test_a_start_value_sets_the_parameter(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/rc.eham")
    result = fmpy.simulate_fmu(str(fmu), output=["c.v"], start_values={"r.R": 2e3})
    t = result["time"]
    exact = np.where(t < 1e-3, 0.0, 5.0 * (1.0 - np.exp(-(t - 1e-3) / 2e-3)))
    assert np.max(np.abs(result["c.v"] - exact)) < 1e-6


def test_the_binary_needs_no_sundials_or_klu(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/rc.eham")
    with zipfile.ZipFile(fmu) as z:
        so = [n for n in z.namelist() if n.startswith("binaries/linux64/")]
        assert so == ["binaries/linux64/RCStep.so"]
        z.extractall(tmp_path / "unzipped")
    ldd = subprocess.run(["ldd", str(tmp_path / "unzipped" / so[0])], capture_output=True, text=True, check=True).stdout
    assert "not found" not in ldd, ldd
    assert "sundials" not in ldd and "klu" not in ldd, ldd


def test_a_tunable_parameter_set_between_steps_acts_from_that_instant(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/rc.eham")
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = fmpy.extract(str(fmu))
    slave = fmpy.fmi2.FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="rc",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0, stopTime=10e-3)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    h = 0.25e-3
    for k in range(16):
        slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    v4 = 5.0 * (1.0 - np.exp(-3.0))
    assert abs(slave.getReal([vr["c.v"]])[0] - v4) < 1e-7
    slave.setReal([vr["source.V"]], [2.0])
    for k in range(16, 40):
        slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        t = (k + 1) * h
        exact = 2.0 + (v4 - 2.0) * np.exp(-(t - 4e-3) / 1e-3)
        assert abs(slave.getReal([vr["c.v"]])[0] - exact) < 1e-7, t
    # An output cannot be set, and a wrong communication point is refused.
    with pytest.raises(Exception):
        slave.setReal([vr["c.v"]], [1.0])
    with pytest.raises(Exception):
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    slave.terminate()
    slave.freeInstance()


def test_an_fmu_of_another_guid_is_not_instantiated(tmp_path):
    fmu = export(tmp_path, ROOT / "examples/rc.eham")
    md = fmpy.read_model_description(str(fmu))
    slave = fmpy.fmi2.FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=fmpy.extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="rc",
    )
    with pytest.raises(Exception):
        slave.instantiate()


def test_model_exchange_agrees_with_ehac_run(tmp_path):
    _, worst = deviations(tmp_path, ROOT / "examples/rc.eham", ["c.v"], fmi_type="ModelExchange", relative_tolerance=1e-10)
    assert worst["c.v"] < 1e-6, worst
    _, worst = deviations(
        tmp_path, ROOT / "examples/pid_loop.eham", ["y", "u"], fmi_type="ModelExchange", relative_tolerance=1e-8
    )
    assert max(worst.values()) < 1e-4, worst
    # The 2 kHz controllers are time events FMPy's integrator stops at; the
    # valves and limiters are state events on the event indicators.
    _, worst = deviations(
        tmp_path,
        ROOT / "examples/eha/inertia.eham",
        ["load.s", "eha.em.w"],
        params=ROOT / "examples/eha/pid/inertia-itse.params",
        fmi_type="ModelExchange",
        relative_tolerance=1e-8,
    )
    # Measured: 7e-5 (position) and 1.5e-3 (motor speed) of the peak.
    assert max(worst.values()) < 3e-3, worst


BALL = """
model BouncingBall
  parameter g: Acceleration = 9.81 m/s^2
  parameter e: Real = 0.8 "coefficient of restitution"
  variable h: Length(start = 1 m)
  variable v: Velocity(start = 0 m/s)
equations
  der(h) = v
  der(v) = -g
  when h < 0 then
    reinit(v, -e * pre(v))
  end
experiment
  stop = 1.7 s, tolerance = 1e-10, interval = 1 ms
end
"""


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_bounces_are_events_at_their_analytical_times(tmp_path, fmi_type):
    model = tmp_path / "ball.eham"
    model.write_text(BALL)
    fmu = export(tmp_path, model)
    assert fmpy.read_model_description(str(fmu)).numberOfEventIndicators == 1
    result = fmpy.simulate_fmu(str(fmu), fmi_type=fmi_type, output=["v"], relative_tolerance=1e-10)
    g, e = 9.81, 0.8
    v1 = (2.0 * g) ** 0.5
    bounces = [(2.0 / g) ** 0.5]
    bounces.append(bounces[0] + 2.0 * e * v1 / g)
    t, v = result["time"], result["v"]
    for k, tb in enumerate(bounces):
        # The speed reverses at the bounce: falling before, rising after, at -e times.
        before = v[t < tb - 1e-9][-1]
        after = v[t > tb + 1e-9][0]
        dt_before = t[t < tb - 1e-9][-1] - tb
        dt_after = t[t > tb + 1e-9][0] - tb
        assert abs(before - (-(e**k) * v1 - g * dt_before)) < 1e-5, (fmi_type, k, before)
        assert abs(after - (e ** (k + 1) * v1 - g * dt_after)) < 1e-5, (fmi_type, k, after)


def test_a_model_without_states_is_co_simulation_only_saying_why(tmp_path):
    model = tmp_path / "algebraic.eham"
    model.write_text(
        "model Algebraic\n  parameter a: Real = 2\n  parameter w: [1/s] = 10\n  variable y: Real\n"
        "equations\n  y = a * sin(w * time)\nexperiment\n  stop = 1 s\nend\n"
    )
    fmu = export(tmp_path, model, message="Co-Simulation only: this model has no states")
    assert fmpy.read_model_description(str(fmu)).modelExchange is None
    result = fmpy.simulate_fmu(str(fmu), output=["y"], start_values={"a": 3.0})
    assert np.max(np.abs(result["y"] - 3.0 * np.sin(10.0 * result["time"]))) < 1e-12
