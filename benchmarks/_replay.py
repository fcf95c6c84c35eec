"""Replay recorded layouts through ``Evaluator.evaluate`` of whichever ``placement`` is imported.

Run by ``bench_evaluate.py --sa`` in a child process, with ``PYTHONPATH`` set to either an
exported older tree of the project or to this one, so that both are timed by the same code in
the same kind of process::

    python benchmarks/_replay.py LOG.json REPEATS

``LOG.json`` holds ``{"scenario": name or file, "layouts": [[pose, ...], ...], "same":
[[bool, ...], ...]}``: each evaluated layout as its cameras' poses ``(x, y,
heading, aperture, range)`` (``range`` ``null`` when infinite), and per slot whether the
annealing run passed the same ``Camera`` object as in the layout before (the evaluators key
their per-step work on object identity, so the replay keeps it). Only APIs that every tree
since the first ``Evaluator`` has are used: ``placement.scenario.load``,
``placement.objective.Evaluator`` and ``placement.camera.Camera(x, y, heading, aperture,
range)``.

Prints one JSON object: the imported package's file, the CPU time per evaluation of each
repeat (after a warm-up of the bounds and the first three layouts, each repeat from the
empty layout), and the objectives of the last repeat.
"""

from __future__ import annotations

import json
import math
import sys
import time


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path, repeats = argv[0], int(argv[1])
    with open(path, encoding="utf-8") as fh:
        log = json.load(fh)
    # one BLAS thread, as the command and the study workers run; imported after numpy
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)

    import placement
    from placement.camera import Camera
    from placement.objective import Evaluator
    from placement.scenario import load

    layouts, last = [], []
    for poses, same in zip(log["layouts"], log["same"], strict=True):
        cams = []
        for i, (pose, keep) in enumerate(zip(poses, same, strict=True)):
            if keep:
                cams.append(last[i])
            else:
                x, y, heading, aperture, rng = pose
                cams.append(Camera(x, y, heading, aperture, math.inf if rng is None else rng))
        last = tuple(cams)
        layouts.append(last)
    ev = Evaluator(load(log["scenario"]))
    ev.J0, ev.J1  # noqa: B018 - bounds and compilation outside the timings
    for lay in layouts[:3]:
        ev.evaluate(lay)
    times, out = [], []
    for _ in range(repeats):
        ev.evaluate(())
        t0 = time.process_time()
        out = [ev.evaluate(lay).objective for lay in layouts]
        times.append((time.process_time() - t0) / len(layouts))
    print(json.dumps({"package": placement.__file__, "times": times, "objectives": out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
