"""Proposal kernels for annealing: resample, perturb, rotate, path-guided, and their mixture."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placement.camera import Layout

from .space import CandidateSpace

__all__ = [
    "FIXED_SIZE_MOVES",
    "MOVES",
    "MoveContext",
    "Proposal",
    "propose",
]

FIXED_SIZE_MOVES = ("resample", "resample_all", "perturb", "rotate", "path_guided")
MOVES = (*FIXED_SIZE_MOVES, "mixed")


@dataclass(frozen=True)
class Proposal:
    """A proposed layout and its Hastings term.

    ``log_ratio`` is ``log q(new -> old) - log q(old -> new)`` when ``reverse`` is ``None``.
    When the reverse density needs the new layout's evaluation (path-guided moves on a
    candidate set), ``log_ratio`` holds ``-log q(old -> new)`` and ``reverse(evaluation)``
    returns ``log q(new -> old)``.
    """

    layout: Layout
    move: str
    log_ratio: float = 0.0
    reverse: object = None

    def total_log_ratio(self, new_evaluation) -> float:
        if self.reverse is None:
            return self.log_ratio
        return self.log_ratio + self.reverse(new_evaluation)


@dataclass(frozen=True)
class MoveContext:
    """What kernels need besides the state: the space, the evaluator and step sizes.

    Attributes
    ----------
    space
        ``ContinuousSpace`` or ``CandidateSpace``.
    evaluator
        For scopes (path-guided moves); never asked to evaluate here.
    sigma_xy
        Perturbation step in metres (continuous) or neighbour radius (candidates).
    sigma_heading
        Perturbation of heading in degrees (continuous).
    weights
        ``{move: weight}`` of the ``mixed`` kernel.
    hastings
        Apply the exact Hastings ratio where it is computable (candidate sets).
    """

    space: object
    evaluator: object
    sigma_xy: float
    sigma_heading: float
    weights: dict
    hastings: bool = True


def _replace(layout: Layout, slot: int, camera) -> Layout:
    return layout[:slot] + (camera,) + layout[slot + 1 :]


# ------------------------------------------------------------------ continuous kernels
def _c_resample(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, ctx.space.sample(rng)), "resample")


def _c_perturb(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    cam = ctx.space.perturb(layout[i], rng, sigma_xy=ctx.sigma_xy, sigma_heading=ctx.sigma_heading)
    return None if cam is None else Proposal(_replace(layout, i, cam), "perturb")


def _c_rotate(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, ctx.space.rotate(layout[i], rng)), "rotate")


def _path_cells_flat(evaluation, nx: int) -> np.ndarray:
    cells = [np.asarray(c, dtype=np.int64).reshape(-1, 2) for c in evaluation.path_cells()]
    if not cells:
        return np.zeros(0, dtype=np.int64)
    c = np.concatenate(cells)
    return c[:, 0] * nx + c[:, 1]


def _uncovered_first(flat: np.ndarray, evaluation) -> np.ndarray:
    """Path cells not yet seen (all path cells when every one is seen)."""
    cov = getattr(evaluation, "coverage", None)
    if cov is None or flat.size == 0:
        return flat
    seen = np.asarray(cov).ravel()[flat]
    return flat[~seen] if not seen.all() else flat


def _c_path_guided(layout, evaluation, ctx, rng):
    # Heuristic in the continuous space: the reverse density of a rejection-sampled pose
    # has no closed form, so no Hastings term is applied (documented in annealing.py).
    nx = ctx.space.grid.nx
    flat = _uncovered_first(_path_cells_flat(evaluation, nx), evaluation)
    if flat.size == 0:
        return None
    f = int(flat[int(rng.integers(flat.size))])
    cam = ctx.space.seeing((f // nx, f % nx), ctx.evaluator, rng)
    if cam is None:
        return None
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, cam), "path_guided")


# ------------------------------------------------------------------ candidate kernels
def _d_resample(layout, evaluation, ctx, rng):
    sp: CandidateSpace = ctx.space
    present = set(sp.indices(layout))
    j = sp.sample_absent(present, rng)
    if j is None:
        return None
    i = int(rng.integers(len(layout)))
    # symmetric: 1 / (n (K - n)) both ways
    return Proposal(_replace(layout, i, sp.candidates[j]), "resample")


def _d_local(layout, ctx, rng, pool_of, move):
    sp: CandidateSpace = ctx.space
    idx = sp.indices(layout)
    present = set(idx)
    i = int(rng.integers(len(layout)))
    old = idx[i]
    avail = [int(j) for j in pool_of(old) if int(j) not in present]
    if not avail:
        return None
    new = avail[int(rng.integers(len(avail)))]
    present_new = (present - {old}) | {new}
    back = [int(j) for j in pool_of(new) if int(j) not in present_new]
    # q(x->y) = 1/(n |avail_x|), q(y->x) = 1/(n |avail_y|): the pools differ in size
    log_ratio = math.log(len(avail)) - math.log(len(back)) if ctx.hastings else 0.0
    return Proposal(_replace(layout, i, sp.candidates[new]), move, log_ratio)


def _d_perturb(layout, evaluation, ctx, rng):
    return _d_local(layout, ctx, rng, lambda k: ctx.space.neighbours(k, ctx.sigma_xy), "perturb")


def _d_rotate(layout, evaluation, ctx, rng):
    return _d_local(layout, ctx, rng, ctx.space.same_position, "rotate")


def _eligible(sp: CandidateSpace, evaluation, present: set[int]):
    """Path cells (uncovered ones first) with a candidate not in ``present`` seeing them.

    Returns ``(cells, n_available)``: flat cells (with multiplicity over pairs) and how many
    absent candidates see each (vectorised over the path: this runs twice per proposal).
    """
    nx = sp.scenario.grid.nx
    flat = _uncovered_first(_path_cells_flat(evaluation, nx), evaluation)
    indptr, _ = sp.seers()
    n = (indptr[flat + 1] - indptr[flat]).astype(np.int64)
    for j in present:
        n -= sp.scope_flat(j)[flat]
    keep = n > 0
    return flat[keep], n[keep]


def _path_density(sp, evaluation, present: set[int], target: int) -> float:
    """q(choose candidate ``target``) of the path-guided kernel in a state (slot factor cancels)."""
    cells, counts = _eligible(sp, evaluation, present)
    if cells.size == 0:
        return 0.0
    sees = sp.scope_flat(target)[cells]
    return float(np.sum(sees / counts)) / cells.size


def _d_path_guided(layout, evaluation, ctx, rng):
    sp: CandidateSpace = ctx.space
    idx = sp.indices(layout)
    present = set(idx)
    cells, counts = _eligible(sp, evaluation, present)
    if cells.size == 0:
        return None
    f = int(cells[int(rng.integers(cells.size))])
    seers = [int(j) for j in sp.seers_of(f) if int(j) not in present]
    new = seers[int(rng.integers(len(seers)))]
    i = int(rng.integers(len(layout)))
    old = idx[i]
    new_layout = _replace(layout, i, sp.candidates[new])
    if not ctx.hastings:
        return Proposal(new_layout, "path_guided")
    forward = _path_density(sp, evaluation, present, new)
    present_new = (present - {old}) | {new}

    def reverse(new_evaluation, _present=present_new, _old=old):
        q = _path_density(sp, new_evaluation, _present, _old)
        return math.log(q) if q > 0.0 else -math.inf

    return Proposal(new_layout, "path_guided", -math.log(forward), reverse)


def _resample_all(layout, evaluation, ctx, rng):
    return Proposal(ctx.space.sample_layout(len(layout), rng), "resample_all")


_CONTINUOUS = {
    "resample": _c_resample,
    "resample_all": _resample_all,
    "perturb": _c_perturb,
    "rotate": _c_rotate,
    "path_guided": _c_path_guided,
}
_DISCRETE = {
    "resample": _d_resample,
    "resample_all": _resample_all,
    "perturb": _d_perturb,
    "rotate": _d_rotate,
    "path_guided": _d_path_guided,
}


def propose(
    move: str, layout: Layout, evaluation, ctx: MoveContext, rng: np.random.Generator
) -> Proposal | None:
    """Draw a fixed-size proposal from the current ``layout`` (non-empty).

    ``move`` is one of ``MOVES``. ``mixed`` picks a kernel with ``ctx.weights`` (independent
    of the state, so each kernel's own Hastings term keeps detailed balance). A kernel that
    finds nothing to propose (no free neighbour, no path cell a camera can see) returns
    ``None`` and ``propose`` falls back to ``resample``; that fallback is state-dependent,
    so in those rare states the chain is a heuristic.
    """
    table = _DISCRETE if isinstance(ctx.space, CandidateSpace) else _CONTINUOUS
    if move == "mixed":
        names = list(ctx.weights)
        w = np.array([ctx.weights[m] for m in names], dtype=float)
        move = names[int(rng.choice(len(names), p=w / w.sum()))]
    prop = table[move](layout, evaluation, ctx, rng)
    if prop is None and move != "resample":
        prop = table["resample"](layout, evaluation, ctx, rng)
    return prop
