"""Benchmark of the study runner: runs per minute with 1 and 2 workers, and the speed-up.

Run ``python benchmarks/bench_study.py [--spec studies/smoke.toml] [--budget N]
[--mode warm|cold|both] [--repeats R]``.

* ``warm``: in this process, the fork server started and warmed first (imports and compiled
  kernels loaded once, ``placement.studies.warm``), then one whole study per setting: the pool, its
  persistent workers and their per-point problems are created and torn down inside the timed
  part. This is the steady state of a long study or of several studies in one process.
* ``cold``: every setting in a fresh interpreter, ``python -m placement.studies.cli study ...``:
  everything counted, interpreter start-up and imports included.

The settings alternate (1, 2, 1, 2, ...) so a change in the machine's load hits both; the
median of ``repeats`` is kept. The load average before and after is printed: the machine is
shared, and a loaded machine cannot show a 2-worker speed-up.

Measured with one BLAS thread per worker (``studies/executors.py``) against NumPy's default
of a thread per core, alternating, ``--mode warm --repeats 5``, two shared cores at load
about 1.4. The smoke study with the limit: 1 worker 3.77-3.80 s, 2 workers 2.23-2.27 s,
ratio 1.67-1.69. Without it: 4.05-4.19 s and 2.32-2.33 s, ratio 1.74-1.80. Both settings
are faster with the limit; the ratio falls because the single worker gains more. Four
paper-20 ``sa`` runs (``--spec`` of one ``sa`` row, ``--repeats 1``): with the limit 24.4 s
and 16.5 s, ratio 1.48. Without it, 2 workers took 65 s, the OpenBLAS threads of the two
workers spinning against each other.

Then each worker became a process pool of its own, so that a worker gets more runs of the
sweep points it has built (``_AffinityQueue``), the fork server's warm-up imports every
solver module (a worker's first run had spent 0.16 s on them), and ``placement study``
starts that server before reading the study. The commit before and after, alternating,
``--mode warm --repeats 3``, three pairs at load about 1.7: 2 workers 2.25-2.62 ->
2.14-2.24 s, 1 worker 4.03-4.29 -> 3.75-4.09 s, ratio 1.64-1.80 -> 1.67-1.92 (the ratio is
at the mercy of the shared cores: the two workers' runs summed take 5-10 % longer than one
worker's on the same runs).

The issue's two measures, final tree, ``--mode warm --repeats 3``, load about 1.3. The smoke
study as it is (200 evaluations a run, runs of 0.01-0.55 s): 1 worker 2.88-3.65 s, 2 workers
1.82-2.29 s, ratio 1.45-1.74 over several runs of the benchmark: with runs this short the
fixed cost of a study (starting and closing the pools, about 40 ms a worker) and the spread
of the shared cores decide the ratio. ``--budget 2000`` (the runs of the README's study):
1 worker 22.50-24.30 s, 2 workers 10.32-11.66 s, ratio 2.16 (the three pairs 2.18, 2.02,
2.23), at least 1.8 in every pair.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "studies" / "smoke.toml"


def _warm_one(spec, workers: int) -> tuple[float, int]:
    from placement.studies.runner import run_study

    out = Path(tempfile.mkdtemp(prefix="bench-study-"))
    try:
        t0 = time.perf_counter()
        # report=False: measure running, not drawing
        df = run_study(spec, out, workers=workers, executor="local", progress=False, report=False)
        dt = time.perf_counter() - t0
        # the machinery's share, whatever the load: wall time not spent inside a run
        busy = float(df["run_time_s"].sum())
        print(f"  {workers} worker(s): wall {dt:.2f} s, inside runs {busy:.2f} s, "
              f"outside runs {dt - busy / workers:.2f} s per worker")
        return dt, len(df)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _cold_one(spec_path: str, budget: int | None, workers: int) -> tuple[float, int]:
    out = Path(tempfile.mkdtemp(prefix="bench-study-"))
    try:
        path = spec_path
        if budget is not None:
            # a copy of the study file with the budget replaced (the CLI has no override);
            # built-in scenario names resolve from anywhere
            import re

            text = Path(spec_path).read_text(encoding="utf-8")
            text, k = re.subn(r"(?m)^budget\s*=.*$", f"budget = {budget}", text)
            if not k:
                text = f"budget = {budget}\n" + text
            path = str(out / "study.toml")
            Path(path).write_text(text, encoding="utf-8")
        cmd = [sys.executable, "-m", "placement.studies.cli", "study", path, "--out", str(out / "r"),
               "--workers", str(workers), "--no-figures", "--quiet"]
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=ROOT, env=env, capture_output=True)
        dt = time.perf_counter() - t0
        n = sum(1 for _ in open(out / "r" / "runs.jsonl", encoding="utf-8"))
        return dt, n
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _table(name: str, times: dict, n: int) -> None:
    rates = {}
    for w, ts in times.items():
        ts = sorted(ts)
        dt = ts[len(ts) // 2]
        rates[w] = 60.0 * n / dt
        print(f"{name}: {w} worker(s): {n} runs in {dt:.2f} s = {rates[w]:.1f} runs/min "
              f"(all: {', '.join(f'{t:.2f}' for t in ts)})")
    base = rates.get(1)
    if base:
        for w, r in rates.items():
            if w != 1:
                print(f"{name}: speed-up {w} workers / 1 worker: {r / base:.2f}x")


def main(argv=None) -> int:
    """Print runs/minute per worker count and the speed-up over 1 worker."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default=str(SMOKE), help="study file (default: studies/smoke.toml)")
    p.add_argument("--repeats", type=int, default=3, help="runs of each setting; median kept")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--mode", default="warm", choices=("warm", "cold", "both"))
    p.add_argument("--budget", type=int, help="override the study's budget (evaluations per run)")
    args = p.parse_args(argv)

    from placement.studies.spec import load_study

    spec = load_study(args.spec)
    if args.budget is not None:
        spec = dataclasses.replace(spec, budget=args.budget)
        print(f"budget overridden: {args.budget} evaluations per run")
    counts = [int(x) for x in args.workers.split(",")]
    print("load average before:", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if args.mode in ("warm", "both"):
        from multiprocessing import forkserver

        from placement.studies.executors import _context

        _context(warm=True)
        t0 = time.perf_counter()
        forkserver.ensure_running()  # the one-off warm-up, outside the timed part
        _warm_one(spec, 1)  # and one untimed study: the scenarios' files in the page cache
        print(f"fork server warm-up and an untimed study: {time.perf_counter() - t0:.2f} s")
        times: dict = {w: [] for w in counts}
        n = 0
        for _ in range(args.repeats):
            for w in counts:
                dt, n = _warm_one(spec, w)
                times[w].append(dt)
        _table("warm", times, n)
    if args.mode in ("cold", "both"):
        times = {w: [] for w in counts}
        n = 0
        for _ in range(args.repeats):
            for w in counts:
                dt, n = _cold_one(args.spec, args.budget, w)
                times[w].append(dt)
        _table("cold", times, n)
    print("load average after:", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
