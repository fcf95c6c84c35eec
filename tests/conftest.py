"""Shared test set-up: a headless matplotlib and the repository root on hand."""

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
