"""Sweeps and optimizer studies on a 2-worker dask.distributed LocalCluster give the
same numbers as on threads, and each worker compiles the model once."""

import numpy as np
import pytest

import ehac

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def test_sweep_on_the_cluster_equals_threads(examples, client):
    m = ehac.compile(examples / "rc.eham")
    m.set("c.C", "2 uF")
    runs = [{"r.R": 500.0 * (k + 1)} for k in range(8)]
    here = m.sweep(runs, threads=2)
    there = m.sweep(runs, client=client)
    for a, b in zip(here, there):
        assert list(a.names) == list(b.names)
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_array_equal(a.values, b.values)
    # R C = 1 ms with R = 500 Ohm and the set C of 2 uF.
    tau = 1e-3
    t = there[0].time
    np.testing.assert_allclose(there[0]["c.v"], np.where(t >= 1e-3, 5 * (1 - np.exp(-(t - 1e-3) / tau)), 0), atol=2.5e-4)
    compiled = client.run(ehac._ehac.compilations)
    assert len(compiled) == 2 and all(n <= 1 for n in compiled.values())
    # Again: no worker compiles a second time.
    m.sweep(runs, client=client)
    assert client.run(ehac._ehac.compilations) == compiled


def test_cluster_sweep_keeps_failed_runs_and_writes_mat(examples, client, tmp_path):
    m = ehac.compile(examples / "rc.eham")
    out = m.sweep([{"r.R": 2e3}, {"c.C": 0.0}], client=client, keep_errors=True)
    assert isinstance(out[1], ehac.SimulationError) and out[1].run == 1
    with pytest.raises(KeyError):
        m.sweep([{"r.Q": 1.0}], client=client)
    # The same file as a run here: parameters and samples.
    out[0].write(tmp_path / "there.mat")
    here = m.copy()
    here.set("r.R", 2e3)
    here.simulate().write(tmp_path / "here.mat")
    assert (tmp_path / "there.mat").read_bytes() == (tmp_path / "here.mat").read_bytes()


STUDY = """
model = "{model}"
stop = 20.0
[step]
time = 1.0
to = 1.0
[signals]
output = "y"
control = "u"
[[parameter]]
name = "Kp"
role = "kp"
[[parameter]]
name = "Ki"
role = "ki"
[[parameter]]
name = "Kd"
role = "kd"
[ziegler_nichols]
ku = 3.0
tu = 2.2214
[pso]
population = 8
generations = 4
seed = 5
"""


def test_optimize_on_the_cluster_equals_threads(examples, client, tmp_path):
    study = tmp_path / "pid.toml"
    study.write_text(STUDY.format(model=(examples / "pid_loop.eham").as_posix()))
    here = ehac.optimize(study, threads=2, output=tmp_path / "threads")
    there = ehac.optimize(study, client=client, output=tmp_path / "dask")
    assert [s["name"] for s in here["stages"]] == [s["name"] for s in there["stages"]]
    assert len(here["stages"]) == 4
    for a, b in zip(here["stages"], there["stages"]):
        assert a["parameters"] == b["parameters"]
        assert a["criteria"] == b["criteria"]
        assert a["ln_cost"] == b["ln_cost"]
    assert (tmp_path / "threads/results.csv").read_text() == (tmp_path / "dask/results.csv").read_text()
