"""The contract of the package on the RC step of examples/rc.eham, whose capacitor
voltage is v(t) = 5 V (1 - exp(-(t - 1 ms) / (R C))) after the step at 1 ms."""

import threading

import numpy as np
import pytest

import ehac


def charged(t, tau):
    return np.where(t >= 1e-3, 5.0 * (1.0 - np.exp(-(t - 1e-3) / tau)), 0.0)


def test_simulate_follows_the_analytical_charge(examples):
    m = ehac.compile(examples / "rc.eham")
    m.set("r.R", 2e3)
    r = m.simulate(stop=0.01)
    assert isinstance(r.time, np.ndarray) and isinstance(r["c.v"], np.ndarray)
    assert isinstance(r.names, np.ndarray) and "c.v" in r.names
    assert r.time[-1] == pytest.approx(0.01)
    np.testing.assert_allclose(r["c.v"], charged(r.time, 2e-3), atol=5e-5 * 5)
    assert r.units["c.v"] == "V"
    assert r.events >= 1


def test_set_does_not_compile_again_and_takes_units(examples):
    m = ehac.compile(examples / "rc.eham")
    before = ehac._ehac.compilations()
    m.set("r.R", "3 kOhm")
    assert m.get("r.R") == 3e3
    r = m.simulate(outputs="c.*")
    assert ehac._ehac.compilations() == before
    assert list(r.names) == ["c.v", "c.i"] or set(r.names) <= {"c.v", "c.i", "c.n.v", "c.p.v", "c.p.i", "c.n.i"}
    np.testing.assert_allclose(r["c.v"], charged(r.time, 3e-3), atol=2.5e-4)
    m.reset()
    assert m.get("r.R") == 1e3


def test_unknown_parameter_is_a_key_error_with_a_suggestion(examples):
    m = ehac.compile(examples / "rc.eham")
    with pytest.raises(KeyError) as e:
        m.set("R", 1.0)
    assert "r.R" in str(e.value)
    with pytest.raises(KeyError) as e:
        m.set("r.Q", 1.0)
    assert "E0602" in str(e.value) and "did you mean `r.R`" in str(e.value)
    with pytest.raises(KeyError):
        m.get("r.X")
    with pytest.raises(ValueError) as e:
        m.set("r.R", "2 uF")
    assert "unit" in str(e.value)


def test_compile_error_carries_the_rendered_diagnostic(tmp_path):
    bad = tmp_path / "bad.eham"
    bad.write_text("model Bad\n  r = Resistor(R = 1 kOhm\nend\n")
    with pytest.raises(ehac.CompileError) as e:
        ehac.compile(bad)
    text = str(e.value)
    assert "bad.eham:" in text and "^" in text
    assert e.value.codes and all(c.startswith("E") for c in e.value.codes)
    assert isinstance(e.value, ehac.Error)


def test_simulate_releases_the_gil(examples):
    m = ehac.compile(examples / "rc.eham")
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.0005)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        # A long run: a tight tolerance over many time constants.
        m.simulate(stop=20.0, interval=1e-4, tolerance=1e-10)
    finally:
        done.set()
        counter.join()
    assert len(ticks) > 5


def test_sweep_equals_single_runs(examples):
    m = ehac.compile(examples / "rc.eham")
    runs = [{"r.R": 1e3}, {"r.R": 2e3}, {"c.C": "2 uF"}]
    rs = m.sweep(runs, threads=2)
    for run, r in zip(runs, rs):
        single = m.copy()
        single.update(run)
        expected = single.simulate()
        np.testing.assert_array_equal(r.values, expected.values)
    np.testing.assert_allclose(rs[1]["c.v"], charged(rs[1].time, 2e-3), atol=2.5e-4)
    assert m.get("r.R") == 1e3, "a sweep leaves the model's own values alone"


def test_sweep_reports_the_failed_run(examples):
    m = ehac.compile(examples / "rc.eham")
    runs = [{"r.R": 1e3}, {"c.C": 0.0}]
    with pytest.raises(KeyError):
        m.sweep([{"r.Q": 1.0}])
    kept = m.sweep(runs, keep_errors=True, threads=2)
    assert isinstance(kept[0], ehac.Result)
    assert isinstance(kept[1], ehac.SimulationError) and kept[1].run == 1
    with pytest.raises(ehac.SimulationError):
        m.sweep(runs, threads=2)


def test_to_pandas(examples):
    pd = pytest.importorskip("pandas")
    r = ehac.compile(examples / "rc.eham").simulate(stop=2e-3)
    frame = r.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert frame.index.name == "time"
    np.testing.assert_array_equal(frame["c.v"].to_numpy(), r["c.v"])


def test_metrics_of_a_first_order_step(examples):
    # The RC step from 0 to 5 V at 1 ms, tau = 1 ms: rise time (10 %-90 %) is
    # tau ln 9, settling into a 2 % band takes tau ln 50, no overshoot, and
    # ITSE = integral of t (5 e^(-t/tau))^2 dt = 25 tau^2 / 4, t from the step.
    r = ehac.compile(examples / "rc.eham").simulate(stop=0.02, interval=1e-6)
    m = r.metrics("c.v", (1e-3, 0.0, 5.0))
    tau = 1e-3
    assert m["rise_time"] == pytest.approx(tau * np.log(9), rel=2e-3)
    assert m["settling_time"] == pytest.approx(tau * np.log(50), rel=2e-3)
    assert m["overshoot"] == pytest.approx(0.0, abs=1e-6)
    assert m["itse"] == pytest.approx(25 * tau**2 / 4, rel=2e-3)
    assert list(m) == ["itse", "rise_time", "settling_time", "overshoot"]


def test_times_atol_and_the_ode_solvers_reach_the_run(examples):
    m = ehac.compile(examples / "rc.eham")
    times = [2e-3, 4e-3, 8e-3]
    for solver in ("ida", "dopri5", "cvode-bdf"):
        r = m.simulate(stop=0.01, times=times, atol=1e-10, tolerance=1e-8, solver=solver, outputs="c.v")
        np.testing.assert_allclose(r.time, times)
        np.testing.assert_allclose(r["c.v"], charged(r.time, 1e-3), atol=1e-5)
    r = m.simulate(stop=0.01, solver="dopri5", step=1e-6, outputs="c.v")
    np.testing.assert_allclose(r["c.v"], charged(r.time, 1e-3), atol=1e-6)
    with pytest.raises(ValueError):
        m.simulate(solver="rk99")


LOWPASS = """model LowPass
  input u: Voltage
  output vc: Voltage
  source = VoltageSource()
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
equations
  u = 1 V
  vc = c.v
connections
  connect(u, source.v_ref)
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 10 ms
end
"""


def test_linearize_gives_the_rc_low_pass():
    m = ehac.compile_string(LOWPASS)
    lin = m.linearize(0.002)
    rc = 1e3 * 1e-6
    assert lin["inputs"] == ["u"] and lin["outputs"] == ["vc"]
    np.testing.assert_allclose(lin["a"], [[-1 / rc]], rtol=1e-12)
    np.testing.assert_allclose(lin["b"], [[1 / rc]], rtol=1e-12)
    np.testing.assert_allclose(lin["c"], [[1.0]], rtol=1e-12)
    assert lin["d"].shape == (1, 1) and lin["d"][0, 0] == 0.0
    np.testing.assert_allclose(lin["eigenvalues"], [-1 / rc], rtol=1e-12)
    # The charge at 2 ms: 1 - exp(-2).
    np.testing.assert_allclose(lin["x"], [1 - np.exp(-2.0)], rtol=1e-4)
    steady = m.linearize(steady=True)
    np.testing.assert_allclose(steady["x"], [1.0], rtol=1e-9)
    with pytest.raises(ValueError):
        m.linearize()
