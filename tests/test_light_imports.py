"""The light entry points stay light: heavy back ends load only when used (docs/architecture.md)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("matplotlib", "casadi", "cvxpy", "dask", "ezdxf", "jinja2")


def _loaded_after_import(module: str, watch=HEAVY) -> list[str]:
    # a fresh interpreter: this test process has imported plenty already
    code = (
        f"import sys, {module}\n"
        f"print(' '.join(m for m in {tuple(watch)!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()


@pytest.mark.parametrize("module", ["placement.objective", "placement.scenario", "studies.cli"])
def test_import_pulls_no_heavy_back_end(module):
    assert _loaded_after_import(module) == []


def test_the_check_sees_a_heavy_import():
    # the same probe on a module that does pull matplotlib, so an empty answer above means
    # something (and not a probe that never finds anything)
    assert _loaded_after_import("placement.plot", ("matplotlib", "cvxpy")) == ["matplotlib"]
