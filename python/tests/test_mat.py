"""MAT v4 results read back with scipy the way DyMat reads Dymola's files: names and
descriptions column by column (`binTrans`), parameters in data_1, trajectories in
data_2, located through dataInfo."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import ehac

scipy_io = pytest.importorskip("scipy.io")


def load(path):
    mat = scipy_io.loadmat(str(path), chars_as_strings=False)
    names = ["".join(c).rstrip() for c in mat["name"].T]
    descriptions = ["".join(c).rstrip() for c in mat["description"].T]
    return mat, names, descriptions


def signal(mat, names, name):
    """A signal's samples through dataInfo, as Modelica result readers do."""
    k = names.index(name)
    matrix, column = mat["dataInfo"][0, k], mat["dataInfo"][1, k]
    if matrix == 0:
        matrix = 2
    data = mat[f"data_{matrix}"]
    return np.sign(column) * data[abs(column) - 1, :]


def test_result_reads_back_with_scipy(examples, tmp_path):
    m = ehac.compile(examples / "rc.eham")
    m.set("r.R", 2e3)
    r = m.simulate()
    path = tmp_path / "rc.mat"
    r.write(path)
    mat, names, descriptions = load(path)
    aclass = ["".join(row).rstrip() for row in mat["Aclass"]]
    assert aclass == ["Atrajectory", "1.1", "", "binTrans"]
    assert names[0] == "time"
    assert set(r.names) | set(m.parameters) == set(names[1:])
    np.testing.assert_array_equal(signal(mat, names, "time"), r.time)
    np.testing.assert_array_equal(signal(mat, names, "c.v"), r["c.v"])
    # A parameter is constant, at both ends of the run, with the value it ran with.
    np.testing.assert_array_equal(signal(mat, names, "r.R"), [2e3, 2e3])
    assert mat["data_1"][0].tolist() == [r.time[0], r.time[-1]]
    assert descriptions[names.index("c.v")] == "[V]"
    assert descriptions[names.index("r.R")] == "[Ohm]"
    assert descriptions[0] == "[s]"


def test_cli_writes_mat_for_a_mat_path(examples, tmp_path):
    binary = os.environ.get("EHAC_BIN") or pathlib.Path(__file__).resolve().parents[2] / "target/release/ehac"
    if not pathlib.Path(binary).exists():
        pytest.skip("the ehac binary is not built (cargo build --release -p ehac-cli)")
    out = tmp_path / "rc.mat"
    subprocess.run(
        [str(binary), "run", str(examples / "rc.eham"), "--param", "r.R=2kOhm", "-o", str(out)],
        check=True,
        capture_output=True,
    )
    mat, names, _ = load(out)
    r = ehac.compile(examples / "rc.eham")
    r.set("r.R", 2e3)
    expected = r.simulate()
    np.testing.assert_array_equal(signal(mat, names, "c.v"), expected["c.v"])
