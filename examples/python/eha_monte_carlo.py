"""Monte Carlo of the EHA (examples/eha/inertia.eham, the ITSE PID set of Dörr et al.
2022) over parameter tolerances, on a Dask cluster: how far the step response's rise
time, settling time and overshoot spread when the load, the pump, the oil and the
friction vary within their tolerances.

    python examples/python/eha_monte_carlo.py                  # 1000 runs, 2-worker LocalCluster
    python examples/python/eha_monte_carlo.py --threads 2      # the same runs on threads
    python examples/python/eha_monte_carlo.py --scheduler tcp://head:8786   # a running cluster

On Slurm, start the workers with dask-jobqueue and pass the scheduler's address (or
build the client in Python: `Client(SLURMCluster(...))`, see python/ehac/dask.py).
Each worker compiles the model once from its text; the runs are the same numbers
wherever they run, so the table depends only on --seed and --runs.
"""

import argparse
import csv
import pathlib
import time

import numpy as np

import ehac

HERE = pathlib.Path(__file__).resolve().parent
MODEL = HERE.parent / "eha" / "inertia.eham"
PID = {"eha.cu.Kp": 7827.556886, "eha.cu.Ki": 806.115288, "eha.cu.Kd": 0.724638}

# Parameter, relative tolerance (uniform within +-tolerance of the nominal value).
TOLERANCES = [
    ("load.m", 0.05),
    ("eha.hp.V_rev", 0.02),
    ("eha.line_a.nu", 0.15),
    ("eha.line_b.nu", 0.15),
    ("eha.em.tau_static", 0.20),
    ("eha.em.d", 0.20),
]
STEP = (0.0, 0.0, 0.005)


def sample(model, runs, seed):
    rng = np.random.default_rng(seed)
    nominal = model.parameters
    return [
        {name: nominal[name] * (1 + tol * rng.uniform(-1, 1)) for name, tol in TOLERANCES}
        for _ in range(runs)
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2, help="workers of the LocalCluster")
    parser.add_argument("--scheduler", help="address of a running Dask scheduler instead of a LocalCluster")
    parser.add_argument("--threads", type=int, help="run on this many threads here instead of Dask")
    parser.add_argument("--out", default="eha-monte-carlo.csv")
    args = parser.parse_args()

    model = ehac.compile(MODEL)
    model.update(PID)
    runs = sample(model, args.runs, args.seed)
    outputs = ["eha.x", "eha.cu.pid.u"]
    started = time.perf_counter()
    if args.threads:
        results = model.sweep(runs, threads=args.threads, outputs=outputs, keep_errors=True)
    else:
        from dask.distributed import Client, LocalCluster

        if args.scheduler:
            client = Client(args.scheduler)
        else:
            client = Client(LocalCluster(n_workers=args.workers, threads_per_worker=1, dashboard_address=None))
        with client:
            results = model.sweep(runs, client=client, outputs=outputs, keep_errors=True)
    seconds = time.perf_counter() - started

    names = [name for name, _ in TOLERANCES]
    criteria = ["itse", "rise_time", "settling_time", "overshoot", "noise"]
    rows, failed = [], 0
    for run, r in zip(runs, results):
        if isinstance(r, ehac.Error):
            failed += 1
            values = [float("nan")] * len(criteria)
        else:
            m = r.metrics("eha.x", STEP, control="eha.cu.pid.u")
            values = [m[c] for c in criteria]
        rows.append([run[n] for n in names] + values)
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names + criteria)
        w.writerows(rows)

    table = np.array(rows)[:, len(names):]
    where = "threads" if args.threads else "dask"
    print(f"{args.runs} runs on {where} in {seconds:.1f} s, {failed} failed; wrote {args.out}")
    print(f"{'criterion':>14} {'p5':>12} {'median':>12} {'p95':>12}")
    for j, c in enumerate(criteria):
        p5, p50, p95 = np.nanpercentile(table[:, j], [5, 50, 95])
        print(f"{c:>14} {p5:12.5g} {p50:12.5g} {p95:12.5g}")
    unsettled = int(np.sum(table[:, criteria.index("settling_time")] >= 0.5 - 1e-9))
    print(f"{unsettled} runs end outside the settling band (settling_time = the run's length, see docs/eha.md)")


if __name__ == "__main__":
    main()
