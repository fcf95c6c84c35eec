"""Benchmark of loading a DXF floor plan against loading the same obstacles written as TOML.

Usage::

    python benchmarks/bench_dxf.py [--repeat 5]

Loads the built-in ``dxf-office`` (ezdxf reads the drawing, shapes become polygons, the
polygons are rasterised), then writes its obstacles as ``[[obstacles]]`` polygons into a TOML
file and loads that (parse and rasterise only). Prints the median CPU time of each and the
ratio DXF / TOML: the price of reading CAD instead of polygons. The two scenarios' masks are
checked to be identical.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["main"]


def _toml_copy(scenario, folder: Path) -> Path:
    from placement.scenarios import builtin_path

    text = builtin_path("dxf-office").read_text(encoding="utf-8")
    head, _, rest = text.partition("[floorplan]")
    # drop the [floorplan] table (up to the next table) and add the polygons instead
    tail = rest[rest.index("\n[", 1) :] if "\n[" in rest else ""
    polys = []
    for ob in scenario.obstacles:
        pts = ", ".join(f"[{x!r}, {y!r}]" for x, y in ob.polygon.tolist())
        see = str(ob.see_through).lower()
        polys.append(f"[[obstacles]]\npolygon = [{pts}]\nsee_through = {see}\n")
    out = folder / "dxf-office-polygons.toml"
    out.write_text(head + "\n".join(polys) + tail, encoding="utf-8")
    return out


def _time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return statistics.median(times)


def main(argv=None) -> int:
    from placement.scenario import load

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args(argv)
    dxf = load("dxf-office")
    with tempfile.TemporaryDirectory() as tmp:
        toml = _toml_copy(dxf, Path(tmp))
        poly = load(toml)
        assert np.array_equal(poly.blocked, dxf.blocked)
        assert np.array_equal(poly.opaque, dxf.opaque)
        t_dxf = _time(lambda: load("dxf-office"), args.repeat)
        t_toml = _time(lambda: load(toml), args.repeat)
    print(f"dxf-office: {len(dxf.obstacles)} obstacles, {dxf.grid.nx} x {dxf.grid.ny} cells")
    print(f"  load from DXF   {t_dxf * 1e3:8.1f} ms")
    print(f"  load from TOML  {t_toml * 1e3:8.1f} ms")
    print(f"  ratio DXF / TOML = {t_dxf / t_toml:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
