"""What the exact solvers share: candidates, tracker, greedy start, bounds, padding, the clock.

Used by ``milp`` (:mod:`placement.solvers.exact.milp`), ``pathbb`` (:mod:`placement.solvers.exact.pathbb`),
``coverage`` and ``exactpolish`` (docs/solvers.md).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.sparse as sp

from placement.camera import Camera
from placement.errors import PlacementInputError

from ..candidates import CandidateSet, candidate_scopes, prepare
from ..headings import (
    MAX_SCOPE_ENTRIES,  # heading-exact sets above this many scope entries are refused
    dense_points,
    forget,
    heading_exact_candidates,
)
from ..space import generate_candidates
from .mip import solve_mip
from .network import Network, check_supported

__all__ = [
    "CANDIDATE_OPTIONS",
    "GREEDY_SHARE",
    "MAX_SCOPE_ENTRIES",
    "Clock",
    "Tracker",
    "check_candidate_options",
    "check_supported",
    "coverage_bound",
    "exact_candidates",
    "exact_setup",
    "greedy",
    "incumbent_indices",
    "local_search",
    "pad_layout",
    "prep_extra",
    "root_bound",
    "snap_camera",
]



# Shares of the time limit by which the candidates' scopes must be done, and their pruning.
# What follows the scopes (matrix, pruning, network) costs about as much again, linear in
# the scope entries, and cannot be interrupted; stopping the scopes at this share leaves
# it the time (measured on concourse: scopes 7 s, then matrix + prune + network 7 s).
PREP_SCOPES_SHARE = 0.45
PREP_PRUNE_SHARE = 0.7
# milp: share of the time left after preparation that the greedy warm start may use
GREEDY_SHARE = 0.5


class Clock:
    """The deadline as HiGHS sees it: less the worst overrun of a solve past its own limit.

    HiGHS checks its time limit only between some phases (presolve of a master with
    millions of nonzeros ran 3.8 s past a 1.7 s limit on gallery's dense set), so each
    solve is given the time left minus the largest overrun seen so far, and none is
    started without at least that much time.
    """

    def __init__(self, deadline: float, limit: float):
        self.deadline = deadline
        self.slack = 0.02 * limit  # before any measurement

    def left(self) -> float:
        return self.deadline - time.perf_counter() - self.slack

    def solve(self, model, **kw):
        given = max(self.left(), 1e-3)
        t = time.perf_counter()
        res = solve_mip(model, time_limit=given, **kw)
        self.slack = max(self.slack, time.perf_counter() - t - given)
        return res



class Tracker:
    """Evaluates layouts of candidate indices through the recorder and keeps the incumbent."""

    def __init__(self, recorder, cameras, net: Network, evaluator=None):
        self.recorder = recorder
        self.cameras = cameras
        self.net = net
        self.best_value = -math.inf
        self.best_set: tuple[int, ...] = ()
        self.cache: dict[tuple[int, ...], tuple[float, list]] = {}
        self.count = 0
        # under k views (docs/model.md §3) "covered" is the evaluator's watched set, kept
        # per evaluated layout (bit-packed): a cell seen but not watched can still gain
        self.evaluator = evaluator
        self.views = net.min_views >= 2
        self._watched: dict[tuple[int, ...], np.ndarray] = {}

    def evaluate(self, chosen, move: str = "") -> tuple[float, list[np.ndarray], np.ndarray]:
        """``(J, per-pair path arc ids, per-pair values)`` of a set of candidate indices."""
        key = tuple(sorted(int(k) for k in chosen))
        if key in self.cache:
            return self.cache[key]
        # BudgetExhausted propagates: each solver catches it where it can still report
        ev = self.recorder.evaluate(tuple(self.cameras[k] for k in key), move=move)
        self.count += 1
        paths = [self.net.path_arcs(self.net.path_from_cells(c)) for c in ev.path_cells()]
        out = (float(ev.objective), paths, np.asarray(ev.values, dtype=np.float64))
        if self.views:
            self._watched[key] = np.packbits(np.asarray(ev.coverage).ravel()[self.net.cells])
        self.cache[key] = out
        if out[0] > self.best_value:
            self.best_value, self.best_set = out[0], key
        return out

    def covered(self, chosen) -> np.ndarray:
        """Free cells seen by the fixed cameras and the chosen candidates.

        Under ``min_views >= 2``: the cells they *watch* (docs/model.md §3). A layout that
        raises a path's cost must watch one more of its cells, and each newly watched cell
        is seen by one of the added cameras, so the gains below (each candidate credited
        with the unwatched path cells it sees) still bound what any completion adds.
        """
        if self.views:
            key = tuple(sorted(int(k) for k in chosen))
            got = self._watched.get(key)
            if got is not None:
                return np.unpackbits(got, count=self.net.n).astype(bool)
            if self.evaluator is None:
                raise ValueError("Tracker.covered under min_views >= 2 needs the evaluator")
            mask = self.evaluator.coverage_mask(tuple(self.cameras[k] for k in key))
            return np.asarray(mask).ravel()[self.net.cells].copy()
        cov = self.net.fixed.copy()
        if len(chosen):
            cov |= np.asarray(self.net.A[:, list(chosen)].sum(axis=1)).ravel() > 0
        return cov

    def need(self, chosen) -> np.ndarray:
        """Per free cell, how many more cameras must see it before it can be watched.

        ``max(1, k - views)``, with ``views`` the fixed and chosen cameras seeing the cell
        (docs/model.md §3: watched needs at least ``k`` cameras that see it).
        """
        net = self.net
        v = net.fixed_views.copy()
        if len(chosen):
            v += np.asarray(net.A[:, list(chosen)].sum(axis=1)).ravel()
        return np.maximum(1.0, net.min_views - v)

    def candidate_gains(
        self, chosen, paths, remaining: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-candidate upper bounds on what it adds to each pair's current path.

        Returns ``G`` (K,) (weighted sum over pairs), ``g`` (K, P) and ``cap`` (P,) (the
        most any cameras can add to each path). Only the candidates that see a cell of a
        current path are touched (through the inverted index ``Network.Ar``); the rest get
        0, so the cost grows with the candidates near the paths, not with ``K``.

        Under ``min_views = k >= 2`` a cell that needs ``m`` more views (:meth:`need`) is
        newly watched only when ``m`` of the added cameras see it, so each is credited with
        ``1/m`` of its weight (the sum of the credits over any added set still bounds the
        gain), and with ``remaining`` (the cameras still to add) cells with ``m`` above it
        are left out: they cannot be watched by any completion.
        """
        net = self.net
        cov = self.covered(chosen)
        W = np.stack([net.path_gains(a, cov) for a in paths], axis=1)  # (n, P)
        if self.views:
            need = self.need(chosen)
            if remaining is not None:
                W[need > remaining] = 0.0
            cap = W.sum(axis=0)
            W = W / need[:, None]
            rows = np.flatnonzero(W.any(axis=1))
            g = np.asarray(net.Ar[rows].T @ W[rows])
            return g @ net.weight, g, cap
        rows = np.flatnonzero(W.any(axis=1))
        sub = net.Ar[rows]  # the path cells' seers, CSR
        # one pass over those entries for every pair; over-counts overlaps: a valid bound
        g = np.asarray(sub.T @ W[rows])
        return g @ net.weight, g, W.sum(axis=0)


def coverage_bound(tracker: Tracker, chosen, paths, cand: np.ndarray, r: int) -> float:
    """An upper bound on what any ``r`` of ``cand`` add to the current paths' weighted cost.

    The added cost ``F(T)`` (each uncovered path cell's weight, summed over the pairs that
    use it, counted once if any camera of ``T`` sees it) is a weighted coverage, so it is
    submodular: for the greedy set ``S`` of ``r`` candidates,
    ``F(OPT) <= F(S) + sum of the r largest marginal gains over S``. Much tighter than the
    sum of the ``r`` largest single gains when the candidates overlap (dense sets).
    """
    net = tracker.net
    if r <= 0 or cand.size == 0:
        return 0.0
    cov = tracker.covered(chosen)
    w = np.zeros(net.n)
    for p, a in enumerate(paths):
        w += net.weight[p] * net.path_gains(a, cov)
    if tracker.views:
        # k views: a cell needing more than r further views cannot be watched by r cameras;
        # the others keep their whole weight (F stays a weighted coverage, an upper bound)
        w[tracker.need(chosen) > r] = 0.0
    rows = np.flatnonzero(w > 0)
    if rows.size == 0:
        return 0.0
    sub = sp.csc_matrix(net.Ar[rows][:, cand])
    wr = w[rows]
    total = 0.0
    for _ in range(r):
        gains = sub.T @ wr
        j = int(np.argmax(gains))
        if gains[j] <= 0:
            return total
        total += float(gains[j])
        wr[sub.indices[sub.indptr[j] : sub.indptr[j + 1]]] = 0.0
    gains = sub.T @ wr
    gains = gains[gains > 0]
    if gains.size > r:
        gains = np.partition(gains, gains.size - r)[-r:]
    return total + float(gains.sum())


def root_bound(tracker: Tracker, count: int) -> float:
    """An upper bound on ``J`` over every ``count``-subset of the tracker's candidates.

    The no-camera paths' costs plus the best ``count`` per-candidate gains on them (each
    capped per pair by the path's uncovered part): what ``pathbb`` bounds its root with.
    Costs one (cached) evaluation and one gain pass, so a solver stopped by its limit before
    any search can still report a bound.
    """
    J, paths, _ = tracker.evaluate((), "init")
    if count <= 0:
        return J
    G, g, cap = tracker.candidate_gains((), paths, count)
    net = tracker.net

    def topsum(v):
        v = v[v > 0]
        if v.size <= count:
            return float(v.sum())
        return float(np.partition(v, v.size - count)[-count:].sum())

    per_pair = sum(net.weight[p] * min(cap[p], topsum(g[:, p])) for p in range(net.P))
    cover = coverage_bound(tracker, (), paths, np.flatnonzero(G > 0), count)
    return J + min(topsum(G), per_pair, cover)


def greedy(
    tracker: Tracker,
    count: int,
    allowed: np.ndarray | None = None,
    deadline: float | None = None,
) -> tuple[int, ...]:
    """Path-guided greedy: add the candidate with the best evaluated gain, ``count`` times.

    Only candidates that see an uncovered cell of a current best-response path can change
    the value, so only they are evaluated, in decreasing order of their path-gain bound
    ``G_k`` (``J(S + k) <= J(S) + G_k``); a round stops as soon as no remaining bound can
    beat the best evaluated gain, so each round still finds the best single addition. When
    none improves, the one with the largest bound is added (it may pay off with later
    cameras). Past ``deadline`` (a ``time.perf_counter`` value) a round takes the best
    candidate evaluated so far, or the one with the largest bound if none was.
    """
    chosen: list[int] = []
    K = tracker.net.K
    ok = np.ones(K, dtype=bool) if allowed is None else allowed.copy()
    J, paths, _ = tracker.evaluate((), "init")
    for _ in range(count):
        G, _, _ = tracker.candidate_gains(chosen, paths, count - len(chosen))
        G[~ok] = 0.0
        G[chosen] = 0.0
        pos = np.flatnonzero(G > 0)
        order = [int(k) for k in pos[np.argsort(-G[pos], kind="stable")]]
        if not order:
            taken = set(chosen)
            rest = next((k for k in np.flatnonzero(ok) if int(k) not in taken), None)
            if rest is None:
                break
            chosen.append(int(rest))
            J, paths, _ = tracker.evaluate(chosen, "greedy")
            continue
        best_k, best = order[0], -math.inf
        for k in order:
            if math.isfinite(best) and J + G[k] <= best + 1e-12 * max(1.0, abs(best)):
                break  # later bounds are smaller: none can beat the best of this round
            if deadline is not None and time.perf_counter() > deadline:
                break
            Jk, _, _ = tracker.evaluate((*chosen, k), "greedy")
            if Jk > best + 1e-12 * abs(best if math.isfinite(best) else 1.0):
                best_k, best = k, Jk
        chosen.append(best_k)
        J, paths, _ = tracker.evaluate(chosen, "greedy")
    return tuple(sorted(chosen))


def local_search(
    tracker: Tracker,
    chosen,
    deadline: float | None = None,
    max_evals: int = 20_000,
) -> tuple[int, ...]:
    """Improve a layout by single swaps until none improves: a better first incumbent.

    Each round drops one camera and looks for the best replacement among the candidates
    that see an uncovered cell of the reduced layout's current paths, in decreasing order
    of their path-gain bound ``G_k`` (``J(S - i + k) <= J(S - i) + G_k``): a drop is given
    up as soon as no remaining bound can beat the current value, so a layout returned
    before the limits is a true swap-local optimum. The first improving swap is taken.
    Stops at ``deadline`` (a ``time.perf_counter`` value) or after ``max_evals`` new
    evaluations (a deterministic work limit); every layout tried is evaluated, so the
    incumbent only ever rises (the exact solvers' bounds do not depend on it).
    """
    current = tuple(sorted(int(k) for k in chosen))
    if not current:
        return current
    J = tracker.evaluate(current, "swap")[0]
    start = tracker.count
    improved = True
    while improved:
        improved = False
        for drop in current:
            rest = tuple(k for k in current if k != drop)
            J_rest, paths, _ = tracker.evaluate(rest, "swap")
            G, _, _ = tracker.candidate_gains(rest, paths, 1)
            G[list(current)] = 0.0
            pos = np.flatnonzero(G > 0)
            tol = 1e-12 * max(1.0, abs(J))
            for k in pos[np.argsort(-G[pos], kind="stable")]:
                if J_rest + G[k] <= J + tol:
                    break  # later bounds are smaller: no swap of ``drop`` can improve
                if tracker.count - start >= max_evals or (
                    deadline is not None and time.perf_counter() > deadline
                ):
                    return current
                cand = tuple(sorted((*rest, int(k))))
                Jk = tracker.evaluate(cand, "swap")[0]
                if Jk > J + tol:
                    current, J, improved = cand, Jk, True
                    break
            if improved:
                break
    return current



def incumbent_indices(
    tracker: Tracker, cset: CandidateSet, cameras, count: int, *, snap: bool, solver: str
) -> tuple[int, ...]:
    """Candidate indices of a starting layout given as cameras (e.g. an ``sa`` result).

    A kept candidate maps to itself. Without ``snap`` a pruned candidate is dropped (a kept
    one dominates it) and any other camera is refused; with ``snap`` both are replaced by
    the kept candidate whose scope is closest to their own (:func:`snap_camera`). At most
    ``count`` indices, sorted.
    """
    pos = {c.pose: i for i, c in enumerate(cset.cameras)}
    orig = {c.pose for c in cset.original}
    idx: list[int] = []
    for c in cameras:
        if c.pose in pos:
            idx.append(pos[c.pose])
        elif snap:
            k = snap_camera(tracker, c, exclude=idx)
            if k is not None:
                idx.append(k)
        elif c.pose not in orig:
            raise PlacementInputError(f"{solver}: incumbent camera {c} is not a candidate")
    return tuple(sorted(set(idx)))[:count]


def snap_camera(tracker: Tracker, camera: Camera, exclude=()) -> int | None:
    """The kept candidate whose scope is most like ``camera``'s (Jaccard over free cells).

    ``camera`` may have any pose (a continuous solver's result); what it sees is read from
    the evaluator. Candidates in ``exclude`` are skipped; ``None`` when the camera sees no
    free cell or no candidate shares one with it. Only a starting point: the exact solvers'
    optimum and bounds do not depend on it.
    """
    net, ev = tracker.net, tracker.evaluator
    if ev is None:
        raise ValueError("snap_camera needs the tracker's evaluator")
    before = np.asarray(ev.view_counts(()), dtype=np.int64)
    seen = (np.asarray(ev.view_counts((camera,)), dtype=np.int64) > before).ravel()[net.cells]
    if not seen.any():
        return None
    # shared cells per candidate from the seen cells' rows of the inverted index (cheap:
    # the whole matrix is not touched); scope sizes from the columns' pointers (CSC)
    inter = np.asarray(net.Ar[np.flatnonzero(seen)].sum(axis=0)).ravel()
    union = np.diff(sp.csc_matrix(net.A).indptr) + seen.sum() - inter
    jac = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    jac[list(exclude)] = -1.0
    k = int(np.argmax(jac))
    return k if jac[k] > 0 else None


def pad_layout(cset: CandidateSet, layout: tuple[Camera, ...], count: int, net: Network):
    """Fill a layout up to ``count`` cameras from the unpruned set (never lowers J)."""
    want = min(count, len(cset.original))
    if len(layout) >= want:
        return layout
    poses = {c.pose for c in layout}
    cov = net.fixed.copy()
    M = cset.original_matrix
    out = list(layout)
    if layout:
        idx = [i for i, c in enumerate(cset.original) if c.pose in poses]
        cov |= np.asarray(M[:, idx].sum(axis=1)).ravel() > 0
    while len(out) < want:
        new = np.asarray(M.T @ (~cov).astype(np.float64)).ravel()
        for i, c in enumerate(cset.original):
            if c.pose in poses:
                new[i] = -1
        i = int(np.argmax(new))
        out.append(cset.original[i])
        poses.add(cset.original[i].pose)
        cov |= M[:, i].toarray().ravel() > 0
    return tuple(out)


CANDIDATE_OPTIONS = ("headings", "stride", "wall_spacing")


def check_candidate_options(opts, solver: str) -> None:
    """Validate the candidate-set overrides ``headings``, ``stride``, ``wall_spacing``."""
    h = getattr(opts, "headings", None)
    if h is not None and h != "exact" and (isinstance(h, bool) or not isinstance(h, int) or h < 1):
        raise PlacementInputError(
            f'{solver}: headings must be "exact" or a whole number >= 1, got {h!r}'
        )
    v = getattr(opts, "stride", None)
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
        raise PlacementInputError(f"{solver}: stride must be a whole number >= 1, got {v!r}")
    v = getattr(opts, "wall_spacing", None)
    if v is not None and not (
        isinstance(v, int | float) and not isinstance(v, bool) and 0 < v < math.inf
    ):
        raise PlacementInputError(f"{solver}: wall_spacing must be > 0 m, got {v!r}")
    v = getattr(opts, "max_scope_entries", MAX_SCOPE_ENTRIES)
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
        raise PlacementInputError(
            f"{solver}: max_scope_entries must be a whole number >= 1, got {v!r}"
        )


def exact_candidates(problem, *, deadline: float | None = None, opts=None):
    """The problem's candidates and, when generated heading-exact, their scopes.

    ``opts`` may override the scenario's ``[placement]`` ``headings``, ``stride`` and
    ``wall_spacing`` for generating the candidates (options of the same names; ``None``
    keeps the scenario's; ignored when the problem or the scenario lists candidates). With
    ``headings = "exact"`` the heading-exact generator
    (:func:`placement.solvers.headings.heading_exact_candidates`) runs here under the deadline and
    hands its scopes on, so they are not computed twice. Returns
    ``(cameras, scopes or None, complete)``.
    """
    sc = problem.scenario
    over = {k: getattr(opts, k, None) for k in CANDIDATE_OPTIONS}
    over = {k: v for k, v in over.items() if v is not None}
    if getattr(problem, "candidates_given", False) or sc.placement.candidates is not None:
        return problem.candidates, None, True
    if over:
        sc = sc.with_placement(**over)
    if sc.placement.headings == "exact":
        cap = getattr(opts, "max_scope_entries", MAX_SCOPE_ENTRIES)
        hc = heading_exact_candidates(sc, deadline=deadline, max_entries=cap)
        forget()
        if len(hc) == 0:  # out of time before the first point: do one anyway
            hc = heading_exact_candidates(sc, points=_first_point(sc), max_entries=cap)
            return hc.cameras, hc.cells, False
        return hc.cameras, hc.cells, hc.complete
    if over:
        return generate_candidates(sc), None, True
    return problem.candidates, None, True


def _first_point(scenario):
    rules = scenario.placement
    pts = dense_points(
        scenario, stride=int(rules.stride), mount=rules.mount, wall_spacing=rules.wall_spacing
    )
    return pts[:1]


def exact_setup(problem, recorder, opts):
    """What every exact solver starts from: the clock, the pruned candidates, the network.

    Returns ``(t0, deadline, count, cset, net, tracker, notes)``; ``opts`` needs
    ``time_limit`` and ``prune``. The deadline is honoured while the candidates are
    generated, their scopes computed and pruned: what is ready by then is used, and
    ``cset.complete`` says whether that is the whole candidate set.
    """
    t0 = time.perf_counter()
    limit = float(opts.time_limit)
    deadline = t0 + limit
    ev = problem.evaluator
    check_supported(ev)
    count = problem.count
    scopes_by = t0 + PREP_SCOPES_SHARE * limit
    cands, scopes, complete = exact_candidates(problem, deadline=scopes_by, opts=opts)
    if scopes is None:
        scopes, complete_scopes = candidate_scopes(ev, cands, deadline=scopes_by)
        if not complete_scopes:
            complete = False
            done = [k for k, c in enumerate(scopes) if c is not None] or [0]
            if scopes[0] is None:
                scopes[0] = candidate_scopes(ev, cands[:1])[0][0]
            cands = tuple(cands[k] for k in done)
            scopes = [scopes[k] for k in done]
    t_scopes = time.perf_counter() - t0
    cset = prepare(
        ev, cands, do_prune=opts.prune, scopes=scopes, deadline=t0 + PREP_PRUNE_SHARE * limit
    )
    cset.timings["scopes"] = t_scopes  # generation and scopes, before prepare
    if not complete:
        cset = dataclasses.replace(cset, complete=False)
    cset.timings["total"] = time.perf_counter() - t0
    net = Network(ev, cset.matrix)
    tracker = Tracker(recorder, cset.cameras, net, ev)
    notes = []
    if not cset.complete:
        notes.append(
            f"time limit reached while preparing candidates: only {len(cset.original)} "
            "prepared, no bound over the full set"
        )
    if count > len(cset.original):
        notes.append(f"count {count} exceeds the {len(cset.original)} candidates: all placed")
    return t0, deadline, count, cset, net, tracker, notes


def prep_extra(cset) -> dict:
    """What the exact solvers report about their candidates in ``extra``."""
    out = {
        "n_candidates": len(cset.original),
        "n_kept": len(cset.cameras),
        "candidates_complete": bool(cset.complete),
        "prep_s": {k: round(float(v), 4) for k, v in cset.timings.items()},
    }
    if cset.pruning is not None:
        out["pruned"] = {
            "empty": cset.pruning.n_empty,
            "duplicate": cset.pruning.n_duplicate,
            "dominated": cset.pruning.n_dominated,
            "complete": bool(cset.pruning.complete),
        }
    return out
