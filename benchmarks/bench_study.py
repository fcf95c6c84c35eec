"""Benchmark of the study runner: runs per minute on the smoke study with 1 and 2 workers."""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

__all__ = ["main"]

SMOKE = Path(__file__).resolve().parents[1] / "studies" / "smoke.toml"


def _one(spec, workers: int, executor: str) -> tuple[float, int]:
    from studies.runner import run_study

    out = Path(tempfile.mkdtemp(prefix="bench-study-"))
    try:
        t0 = time.perf_counter()
        # report=False: measure running (process start-up included), not drawing
        df = run_study(spec, out, workers=workers, executor=executor, progress=False, report=False)
        return time.perf_counter() - t0, len(df)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main(argv=None) -> int:
    """Print runs/minute for each worker count and the speed-up of 2 workers over 1."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--spec", default=str(SMOKE), help="study file (default: studies/smoke.toml)")
    p.add_argument(
        "--repeats", type=int, default=1, help="runs of each setting; the median is kept"
    )
    p.add_argument("--executor", default="local", choices=("local", "dask"))
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument(
        "--budget",
        type=int,
        help="override the study's budget (the smoke runs are so short that worker start-up, "
        "about 3 s per process, dominates; a larger budget shows the steady state)",
    )
    args = p.parse_args(argv)

    import dataclasses

    from studies.spec import load_study

    spec = load_study(args.spec)
    if args.budget is not None:
        spec = dataclasses.replace(spec, budget=args.budget)
        print(f"budget overridden: {args.budget} evaluations per run")
    rates = {}
    for w in (int(x) for x in args.workers.split(",")):
        times = []
        for _ in range(args.repeats):
            dt, n = _one(spec, w, args.executor)
            times.append(dt)
        times.sort()
        dt = times[len(times) // 2]
        rates[w] = 60.0 * n / dt
        print(
            f"{args.executor} executor, {w} worker(s): {n} runs in {dt:.1f} s = {rates[w]:.1f} runs/min"
        )
    if 1 in rates:
        for w, r in rates.items():
            if w != 1:
                print(f"speed-up {w} workers / 1 worker: {r / rates[1]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
