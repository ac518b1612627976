"""Sweeps on a Dask cluster (`dask.distributed`): each worker compiles the model once
from its text, keeps it, and runs the parameter sets it is given.

The results are the same numbers as a sweep on threads: a run depends only on the
compiled model and its parameters, never on where it runs. Point a `Client` at any
cluster, e.g. Slurm through dask-jobqueue:

    from dask_jobqueue import SLURMCluster
    from dask.distributed import Client
    cluster = SLURMCluster(cores=8, processes=8, memory="16GB", walltime="01:00:00")
    cluster.scale(jobs=4)
    results = model.sweep(runs, client=Client(cluster))

The workers need ehac installed (`pip install ./python`) and, for models that use
`libraries`, the same directories (a shared file system).
"""

from __future__ import annotations

import os
import threading
from typing import Any, Dict, List, Tuple

from . import _ehac

_compiled: Dict[Tuple, "_ehac.Model"] = {}
_lock = threading.Lock()


def _model(source) -> "_ehac.Model":
    """The worker's compiled model for `source`, compiled on first use."""
    key = source.key()
    with _lock:
        model = _compiled.get(key)
        if model is None:
            model = _compiled[key] = source.compile()
        return model


def _run(source, assigned: Dict[str, Any], run: Dict[str, Any], settings: Dict[str, Any]):
    """One run on a worker: its samples as plain data, or the error's message."""
    model = _model(source).copy()
    for name, value in list(assigned.items()) + list(run.items()):
        model.set(name, value)
    try:
        result = model.simulate(_ehac.Options(**settings))
    except _ehac.SimulationError as e:
        return ("error", str(e), list(getattr(e, "codes", [])))
    return ("ok", result.names, result.units, result.data(), result.events)


def _run_chunk(source, assigned: Dict[str, Any], runs: List[Dict[str, Any]], settings: Dict[str, Any]):
    return [_run(source, assigned, run, settings) for run in runs]


def _on_workers(client, source, assigned: Dict[str, Any], runs: List[Dict[str, Any]], settings: Dict[str, Any]):
    """The replies of `runs`, in order. Runs go out in chunks, four per worker, so
    that a short simulation does not cost a scheduler round trip of its own."""
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    size = max(1, -(-len(runs) // (4 * workers)))
    chunks = [runs[k : k + size] for k in range(0, len(runs), size)]
    n = len(chunks)
    futures = client.map(_run_chunk, [source] * n, [assigned] * n, chunks, [settings] * n, pure=False)
    return [reply for chunk in client.gather(futures) for reply in chunk]


def sweep(client, model, runs: List[Dict[str, Any]], settings: Dict[str, Any], keep_errors: bool) -> List[Any]:
    """Runs `runs` on the client's workers; the results come back in order."""
    from . import Result, SimulationError

    source = client.scatter(model._source, broadcast=True)
    results: List[Any] = []
    for k, reply in enumerate(_on_workers(client, source, model._assigned, runs, settings)):
        if reply[0] == "error":
            err = SimulationError(reply[1])
            err.codes, err.run = reply[2], k
            if not keep_errors:
                raise err
            results.append(err)
            continue
        # The samples, with this run's parameters on the client's own model.
        local = model.copy()
        local.update(runs[k])
        _, names, units, data, events = reply
        results.append(Result(_ehac.Result.from_samples(local._native, names, units, data, events)))
    return results


def optimizer_batch(client):
    """The optimizer's hook: runs a PSO generation's simulations on the workers.

    The study's model is read here once, sent to every worker and compiled there on
    first use; each reply is the samples of one run, or `None` for a failed run
    (which the optimizer scores `+inf`, as on threads).
    """
    from . import _Source

    scattered = {}

    def batch(job, points):
        path, libraries = os.fspath(job["model"]), [os.fspath(d) for d in job["libraries"]]
        key = (path, job["model_name"], tuple(libraries), job["interpreter"])
        if key not in scattered:
            with open(path, encoding="utf-8") as f:
                text = f.read()
            source = _Source(text, path, job["model_name"], libraries, job["interpreter"])
            scattered[key] = client.scatter(source, broadcast=True)
        source = scattered[key]
        runs = [dict(zip(job["names"], x)) for x in points]
        replies = _on_workers(client, source, {}, runs, job["options"])
        return [None if r[0] == "error" else tuple(r[1:]) for r in replies]

    return batch
