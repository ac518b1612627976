"""ehac from Python: compile an acausal model (.eham) once, set parameters, simulate
many times, in parallel threads or on a Dask cluster.

>>> import ehac
>>> m = ehac.compile("examples/rc.eham")
>>> m.set("r.R", 2e3)                 # or "2 kOhm"; no recompilation
>>> r = m.simulate(stop=0.01)         # the GIL is released while it runs
>>> r.time, r["c.v"], r.names         # numpy arrays
>>> rs = m.sweep([{"r.R": 1e3}, {"r.R": 2e3}], threads=2)

Values are in SI units. Errors carry ehac's rendered diagnostic (file:line:col and a
caret): `CompileError`, `SimulationError`, `StudyError`, all `ehac.Error`; an unknown
parameter name is a `KeyError` naming the similar ones.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _ehac
from ._ehac import CompileError, Error, SimulationError, StudyError

__all__ = [
    "compile",
    "compile_string",
    "optimize",
    "Model",
    "Result",
    "Error",
    "CompileError",
    "SimulationError",
    "StudyError",
]

Value = Union[float, str]


def compile(
    path: Union[str, os.PathLike],
    *,
    model: Optional[str] = None,
    libraries: Sequence[Union[str, os.PathLike]] = (),
    interpreter: bool = False,
) -> "Model":
    """Compiles the model file `path` (default model: the last one in the file).

    `libraries` are extra component directories (EHAC_LIBRARY_PATH is searched too);
    `interpreter` evaluates with the tape interpreter instead of native code (same
    results, slower). Raises `CompileError` with the rendered diagnostic.
    """
    path = os.fspath(path)
    libraries = [os.fspath(d) for d in libraries]
    native = _ehac.compile(path, model=model, libraries=libraries, interpreter=interpreter)
    with open(path, encoding="utf-8") as f:
        text = f.read()
    return Model(native, _Source(text, path, model, libraries, interpreter))


def compile_string(
    text: str,
    *,
    name: str = "<string>",
    model: Optional[str] = None,
    libraries: Sequence[Union[str, os.PathLike]] = (),
    interpreter: bool = False,
) -> "Model":
    """Compiles model source text; `name` is the file name its diagnostics show."""
    libraries = [os.fspath(d) for d in libraries]
    native = _ehac.compile_string(text, name=name, model=model, libraries=libraries, interpreter=interpreter)
    return Model(native, _Source(text, name, model, libraries, interpreter))


class _Source:
    """What a Dask worker needs to compile the same model: its text and options."""

    def __init__(self, text: str, name: str, model: Optional[str], libraries: List[str], interpreter: bool):
        self.text, self.name, self.model = text, name, model
        self.libraries, self.interpreter = libraries, interpreter

    def key(self) -> Tuple:
        return (self.text, self.name, self.model, tuple(self.libraries), self.interpreter)

    def compile(self) -> "_ehac.Model":
        return _ehac.compile_string(
            self.text, name=self.name, model=self.model, libraries=self.libraries, interpreter=self.interpreter
        )


def _settings(outputs, times, **given) -> Dict[str, Any]:
    """The keyword arguments of `_ehac.Options`, as plain data (Dask sends them)."""
    return dict(given, outputs=_outputs(outputs), times=None if times is None else [float(t) for t in times])


class Model:
    """A compiled model and the parameter values of its next simulation.

    Setting a parameter never compiles again; `copy()` gives an independent set of
    values over the same compiled code.
    """

    def __init__(self, native: "_ehac.Model", source: _Source, assigned: Optional[Dict[str, Value]] = None):
        self._native = native
        self._source = source
        # What `set` was given, in order: a Dask worker repeats it on its own copy.
        self._assigned: Dict[str, Value] = dict(assigned or {})

    @property
    def name(self) -> str:
        """The model's name in the source."""
        return self._native.name

    @property
    def warnings(self) -> str:
        """Warnings of the compilation, rendered; empty when there are none."""
        return self._native.warnings

    @property
    def is_native(self) -> bool:
        """True when the residual and Jacobian run as generated machine code."""
        return self._native.is_native

    @property
    def variables(self) -> List[str]:
        """Every variable a simulation can record."""
        return self._native.variables

    @property
    def units(self) -> Dict[str, str]:
        """The unit of every parameter and variable (`1` when dimensionless)."""
        return dict(self._native.units)

    @property
    def parameters(self) -> Dict[str, float]:
        """The current value of every parameter (SI), derived ones evaluated."""
        return dict(self._native.parameters())

    @property
    def settable(self) -> List[str]:
        """The parameters `set` accepts (all but the structural ones)."""
        return self._native.settable()

    def get(self, name: str) -> float:
        """The current value of a parameter; `KeyError` for an unknown name."""
        return self._native.get(name)

    def __getitem__(self, name: str) -> float:
        return self.get(name)

    def __setitem__(self, name: str, value: Value) -> None:
        self.set(name, value)

    def set(self, name: str, value: Value) -> None:
        """Sets a parameter for the following simulations, in SI units or as text
        with a unit (`"2 kOhm"`). `KeyError` for an unknown name (with the similar
        names), `ValueError` for a structural parameter or a unit of the wrong kind.
        """
        self._native.set(name, value)
        self._assigned.pop(name, None)
        self._assigned[name] = value

    def update(self, values: Mapping[str, Value]) -> None:
        """Sets several parameters."""
        for name, value in values.items():
            self.set(name, value)

    def reset(self) -> None:
        """Forgets every `set`: back to the source's values."""
        self._native.reset()
        self._assigned.clear()

    def copy(self) -> "Model":
        """An independent parameter set over the same compiled model."""
        return Model(self._native.copy(), self._source, self._assigned)

    def simulate(
        self,
        stop: Optional[float] = None,
        *,
        start: Optional[float] = None,
        interval: Optional[float] = None,
        tolerance: Optional[float] = None,
        outputs: Union[str, Sequence[str], None] = None,
        atol: Optional[float] = None,
        times: Optional[Sequence[float]] = None,
        solver: Optional[str] = None,
        step: Optional[float] = None,
    ) -> "Result":
        """Simulates with the current parameters; unset options come from the
        model's `experiment` section. `outputs` are name patterns with `*` (default:
        every variable). `atol` is the absolute tolerance (scaled by each unknown's
        `nominal`), `times` records only at these times, `solver` is `ida` (default),
        `dopri5`, `erk:TABLE`, `esdirk`, `cvode-bdf` or `cvode-adams`, and `step` the
        fixed step of an explicit method. Releases the GIL while it runs; raises
        `SimulationError` (and `ValueError` for an unknown solver).
        """
        settings = _settings(
            outputs, times, start=start, stop=stop, interval=interval, tolerance=tolerance, atol=atol, solver=solver, step=step
        )
        return Result(self._native.simulate(_ehac.Options(**settings)))

    def linearize(
        self,
        at: Optional[float] = None,
        *,
        steady: bool = False,
        tolerance: Optional[float] = None,
        atol: Optional[float] = None,
        solver: Optional[str] = None,
    ) -> Dict[str, Any]:
        """The linear model `dx' = A dx + B du`, `dy = C dx + D du` of the model's
        declared inputs and outputs (the states where it declares no outputs) about
        the time `at` of a run, or with `steady=True` a steady state: a dict with
        `time`, `states`, `inputs`, `outputs`, the point `x` and `u`, the matrices
        `a`, `b`, `c`, `d` and the `eigenvalues` of A (numpy arrays). Raises
        `SimulationError`.
        """
        settings = _settings(None, None, tolerance=tolerance, atol=atol, solver=solver)
        lin = self._native.linearize(_ehac.Options(**settings), at=at, steady=steady)
        shapes = {"a": ("states", "states"), "b": ("states", "inputs"), "c": ("outputs", "states"), "d": ("outputs", "inputs")}
        for key, (rows, cols) in shapes.items():
            lin[key] = np.array(lin[key], dtype=float).reshape(len(lin[rows]), len(lin[cols]))
        lin["x"], lin["u"] = np.array(lin["x"], dtype=float), np.array(lin["u"], dtype=float)
        lin["eigenvalues"] = np.array([complex(re, im) for re, im in lin["eigenvalues"]])
        return lin

    def sweep(
        self,
        runs: Iterable[Mapping[str, Value]],
        *,
        threads: Optional[int] = None,
        client: Any = None,
        keep_errors: bool = False,
        stop: Optional[float] = None,
        start: Optional[float] = None,
        interval: Optional[float] = None,
        tolerance: Optional[float] = None,
        outputs: Union[str, Sequence[str], None] = None,
        atol: Optional[float] = None,
        times: Optional[Sequence[float]] = None,
        solver: Optional[str] = None,
        step: Optional[float] = None,
    ) -> List[Union["Result", SimulationError]]:
        """One simulation per parameter set (each on top of the current values), in
        the order given.

        The runs go to `threads` threads of this process (default: one per core), or,
        given a `dask.distributed.Client` as `client`, to its workers, each of which
        compiles the model once from its text and keeps it. A failed run raises its
        `SimulationError` (its `run` attribute is the index), or with `keep_errors`
        stands in the list in the run's place. The other options are `simulate`'s.
        """
        runs = [dict(r) for r in runs]
        settings = _settings(
            outputs, times, start=start, stop=stop, interval=interval, tolerance=tolerance, atol=atol, solver=solver, step=step
        )
        options = _ehac.Options(**settings)
        if client is None:
            items = [list(r.items()) for r in runs]
            return [_wrap(x) for x in self._native.sweep(items, options, threads, keep_errors)]
        from . import dask as _dask

        # Unknown names and bad values fail here, before anything is sent.
        probe = self.copy()
        for run in runs:
            probe.update(run)
        return _dask.sweep(client, self, runs, settings, keep_errors)


def _outputs(outputs: Union[str, Sequence[str], None]) -> List[str]:
    return [outputs] if isinstance(outputs, str) else list(outputs or ())


def _wrap(x: Any) -> Any:
    return Result(x) if isinstance(x, _ehac.Result) else x


class Result:
    """The samples of one simulation: one row per output time, and a row before and
    after each event (so an event time appears twice)."""

    def __init__(self, native: "_ehac.Result"):
        self._native = native
        names = native.names
        data = np.frombuffer(native.data(), dtype="<f8").reshape(-1, len(names) + 1)
        self._data = data
        self._columns = {n: j + 1 for j, n in enumerate(names)}
        self._units = dict(zip(names, native.units))

    @property
    def time(self) -> np.ndarray:
        """The output times (s)."""
        return self._data[:, 0]

    @property
    def names(self) -> np.ndarray:
        """The recorded variables, in column order."""
        return np.array(self._native.names, dtype=str)

    @property
    def units(self) -> Dict[str, str]:
        """The unit of every recorded variable."""
        return dict(self._units)

    @property
    def values(self) -> np.ndarray:
        """All samples, shape (times, variables), columns in the order of `names`."""
        return self._data[:, 1:]

    @property
    def events(self) -> int:
        """How many events the run handled."""
        return self._native.events

    @property
    def stats(self) -> Dict[str, int]:
        """Solver statistics: steps, residual and Jacobian evaluations."""
        return self._native.stats()

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[:, self._columns[name]]
        except KeyError:
            raise KeyError(f"no variable `{name}` in the result; recorded: {', '.join(self._columns)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._columns

    def __len__(self) -> int:
        return len(self._data)

    def final(self, name: str) -> float:
        """The last sample of a variable."""
        return float(self[name][-1])

    def to_pandas(self):
        """A pandas DataFrame indexed by time (pandas must be installed)."""
        import pandas as pd

        frame = pd.DataFrame(self.values, columns=list(self._columns), index=pd.Index(self.time, name="time"))
        return frame

    def write(self, path: Union[str, os.PathLike]) -> None:
        """Writes the result as MAT v4 (the Dymola/OpenModelica layout, parameters
        included) when `path` ends in `.mat`, else as ehac's CSV."""
        self._native.write(os.fspath(path))

    def metrics(
        self,
        output: str,
        step: Tuple[float, float, float],
        *,
        control: Optional[str] = None,
        band: float = 0.02,
    ) -> Dict[str, float]:
        """The step-response criteria of `ehac metrics` (Dörr et al. 2022, Eq. 7-11):
        `step` is (time, from, to) in SI units; ITSE, rise time, settling time
        (within `band` of the step height), overshoot and, given the controller
        output `control`, its noise."""
        return dict(self._native.metrics(output, tuple(step), control, band))


def optimize(
    study: Union[str, os.PathLike],
    *,
    threads: Optional[int] = None,
    client: Any = None,
    resume: bool = False,
    output: Union[str, os.PathLike, None] = None,
    progress: bool = False,
) -> Dict[str, Any]:
    """Runs an optimizer study file (TOML, as `ehac optimize`): Ziegler–Nichols, then
    the PSO loops. Returns the report: `stages` (name, parameters, criteria, ln_cost,
    ...), `simulations`, `seconds`, `files` written and the `markdown` table. Raises
    `StudyError`.

    The PSO's simulations run on `threads` threads (default: one per core) or, given
    a `dask.distributed.Client`, on its workers (Ziegler–Nichols' bisection and the
    table's rows run here). The swarm is deterministic, so for the same seed both
    end with the same table.
    """
    out = os.fspath(output) if output is not None else None
    batch = None
    if client is not None:
        from . import dask as _dask

        batch = _dask.optimizer_batch(client)
    return _ehac.optimize(os.fspath(study), threads=threads, resume=resume, output=out, progress=progress, batch=batch)
