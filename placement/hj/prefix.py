"""Values at start cells by Dial's Dijkstra that keeps the unchanged prefix of its last search.

The annealing step of a small plan: one camera moved, and the early-exit Dijkstra of a target
settles most of the plan, so A*'s heuristic saves little and its heap costs more per cell
than Dial's buckets (see the notes in :mod:`placement.hj.graph`). :class:`PrefixSolver` runs
Dial's early-exit Dijkstra from each target until all its starts are settled, and on the next
call starts again not from the target but from the part of the last search that the change of
coverage cannot have touched.

Exactness of the prefix. Let ``D`` be the cells whose ``v`` differs from the coverage the
last search ran on, ``N[D]`` those cells and their neighbours (the cells with an arc whose
cost changed), and ``L`` the least old value in ``N[D]``. Every cell whose old value is
below ``L`` keeps it, and every cell whose new value is below ``L`` had it before: the old
predecessor chain of such a cell runs through values below ``L``, so off ``N[D]``, on arcs of
unchanged cost, and gives the same sum; and a first cell whose new value fell below its old
one would have a new predecessor below ``L`` with its old value, joined by an arc of
unchanged cost, which the old value already allowed. So the cells the last search settled in
the buckets below both ``L``'s bucket and its last bucket (all of whose cells it settled) are
exactly the cells of those buckets under the new ``v``, with the same values. The search then
continues Dial's way from that bucket: the arcs of the prefix's cells within the costliest
arc of it are relaxed once (a cheaper cell has all its neighbours in the prefix; no prefix
cell is popped again) and the queue goes on as it would have. Values are the fixpoint the
notes in :mod:`placement.hj.graph` describe, the same bits as every other solve, and paths are
the canonical ones (the same walk).

When no settled cell is in ``N[D]`` (``L`` infinite), the search would repeat itself step
for step and is kept whole, paths included (the first reuse rule of
:class:`~placement.hj.graph.GoalSolver`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .graph import MAX_BUCKET_SPAN, GraphPlan, arc_cost_table, dijkstra_grid, walk_canonical

__all__ = ["PrefixSolver", "unpack_paths"]

_U = np.uintp
# An index cast to unsigned: numba then emits no wraparound code for a negative index (the
# bucket searches of placement.hj.graph do the same in their hot loops).


@njit(cache=True)
def _prefix_kernel(legal, vb, u8, i32, flt, ints, counts, old, new, out):
    """One call of :meth:`PrefixSolver.solve` or :meth:`PrefixSolver.step`; the state arrays
    are packed (see below) because on a small plan the call itself would otherwise cost
    about as much as the search.

    ``step``'s coverage update comes first: ``counts`` (int32) and ``vb`` (the union, uint8)
    lose the scope ``old`` and gain ``new`` (``(ny, nx)`` bool masks, both empty for
    ``solve``), as
    :meth:`placement.coverage.Coverage.replace_trusted` does.

    * ``ints``: ``nmove, n, T, m, nx, reuse, ring_mask, cap, band``; the move offsets; the ``T``
      targets; the ``T + 1`` start pointers; the ``m`` starts; the ``m`` path lengths; per
      target whether a search is on record, its settled count, its reached count, whether
      this call searched it, and how many settled cells it kept from its record; the running
      totals of searches, targets kept whole, settled cells and settled cells kept.
    * ``u8``: the previous call's coverage (n), the start marks (n), per target the cells
      from which a start can be reached (n), per target the settled flags (n).
    * ``i32``: the changed cells (n), the paths (``m * n``, start ``j``'s at ``j * n``), per
      target the settled cells in order (n) and the reached ones (n), the bucket entries'
      cells and links (``cap`` each) and the ring's heads.
    * ``flt``: the arc-cost table (``3 nmove``), the move directions (``2 nmove``), the
      inverse bucket width, the ``m`` values, per target the labels (n, inf unreached).

    * the last ``P + 1`` entries of ``ints``: the output slot of each of ``P`` pairs, then
      ``P``; the last ``P`` of ``flt``: the pairs' norms (see :meth:`PrefixSolver.set_pairs`).

    Writes into ``out`` (float64, at least :attr:`PrefixSolver.out_size` long) the status
    (-1 if a walk failed, else 0), the number of targets searched, the ``m`` starts'
    values, the ``P`` pairs' values and their normalised values (value / norm, the same
    division as NumPy's), the ``m + 1`` path pointers and the starts' paths one after
    another (flat cells, exact in float64); returns how many entries it wrote, or -1 if a
    walk failed (the status, read without a NumPy scalar). The caller
    allocates ``out``: an array made here would cost the call more than the allocation in
    NumPy (numba's boxing of a new array, about 0.6 us).
    """
    nmove = ints[0]
    n = ints[1]
    T = ints[2]
    m = ints[3]
    nx = ints[4]
    reuse = ints[5]
    ring_mask = ints[6]
    cap = ints[7]
    band = ints[8]
    o = 9
    offsets = ints[o : o + nmove]
    o += nmove
    targets = ints[o : o + T]
    o += T
    start_ptr = ints[o : o + T + 1]
    o += T + 1
    starts = ints[o : o + m]
    o += m
    path_len = ints[o : o + m]
    o += m
    have = ints[o : o + T]
    o += T
    npopped = ints[o : o + T]
    o += T
    ntouched = ints[o : o + T]
    o += T
    searched = ints[o : o + T]
    o += T
    kept_cells = ints[o : o + T]
    o += T
    totals = ints[o : o + 4]
    vlast = u8[0:n]
    isstart = u8[n : 2 * n]
    changed = i32[0:n]
    paths = i32[n : n + m * n]
    lists0 = n + m * n
    bnode = i32[lists0 + 2 * T * n : lists0 + 2 * T * n + cap]
    bnext = i32[lists0 + 2 * T * n + cap : lists0 + 2 * T * n + 2 * cap]
    head = i32[lists0 + 2 * T * n + 2 * cap : lists0 + 2 * T * n + 2 * cap + ring_mask + 1]
    f = 0
    table = flt[f : f + 3 * nmove]
    f += 3 * nmove
    align = flt[f : f + 2 * nmove]
    f += 2 * nmove
    inv_width = flt[f]
    f += 1
    values = flt[f : f + m]
    f += m
    status = 0
    nchanged = 0
    if old.size > 0:
        old = old.reshape(n)
        new = new.reshape(n)
        for q in range(n):
            c = counts[q] + (np.int32(new[q]) - np.int32(old[q]))
            counts[q] = c
            x = np.uint8(c > 0)
            vb[q] = x
            if x != vlast[q]:
                changed[nchanged] = q
                nchanged += 1
                vlast[q] = x
    else:
        for q in range(n):
            if vb[q] != vlast[q]:
                changed[nchanged] = q
                nchanged += 1
                vlast[q] = vb[q]
    for ti in range(T):
        src = targets[ti]
        reach = u8[(2 + ti) * n : (3 + ti) * n]
        popped = u8[(2 + T + ti) * n : (3 + T + ti) * n]
        plist = i32[lists0 + 2 * ti * n : lists0 + (2 * ti + 1) * n]
        touched = i32[lists0 + (2 * ti + 1) * n : lists0 + (2 * ti + 2) * n]
        g = flt[f + ti * n : f + (ti + 1) * n]
        j0 = start_ptr[ti]
        j1 = start_ptr[ti + 1]
        npop = npopped[ti]
        keep = 0
        b0 = 0
        if have[ti] == 1 and reuse == 1:
            # the least settled value next to or on a changed cell
            low = np.inf
            for i in range(nchanged):
                c = changed[i]
                uc = _U(c)
                if popped[uc] != 0 and g[uc] < low:
                    low = g[uc]
                lm = legal[uc]
                for k in range(nmove):
                    if (lm >> k) & 1:
                        w = _U(c + offsets[_U(k)])
                        if popped[w] != 0 and g[w] < low:
                            low = g[w]
            if low == np.inf:
                # nothing the search read has changed: it would repeat itself
                searched[ti] = 0
                continue
            if npop > 0:
                # the buckets below both low's and the last settled cell's (the last search
                # emptied every bucket below its last one) hold the same cells and values
                b0 = np.int64(low * inv_width)
                blast = np.int64(g[plist[npop - 1]] * inv_width)
                if blast < b0:
                    b0 = blast
                while keep < npop and np.int64(g[plist[keep]] * inv_width) < b0:
                    keep += 1
        searched[ti] = 1
        kept_cells[ti] = keep
        # forget the rest of the record: its settled flags, then every label not kept
        if 4 * ntouched[ti] > n:
            # most of the plan: passes over it that the compiler vectorises
            for q in range(n):
                popped[q] = 0
            for i in range(keep):
                popped[_U(plist[i])] = 1
            for q in range(n):
                g[q] = g[q] if popped[q] != 0 else np.inf
        else:
            for i in range(keep, npop):
                popped[_U(plist[i])] = 0
            for i in range(ntouched[ti]):
                q = _U(touched[i])
                if popped[q] == 0:
                    g[q] = np.inf
        ntouch = 0
        for i in range(keep):
            touched[i] = plist[i]
        ntouch = keep
        npop = keep
        for b in range(ring_mask + 1):
            head[b] = -1
        ne = 0
        remaining = 0
        for j in range(j0, j1):
            s = starts[j]
            if isstart[s] == 0 and reach[s] != 0 and popped[s] == 0:
                isstart[s] = 1
                remaining += 1
        cur = 0
        if keep == 0:
            if reach[src] != 0 and remaining > 0:
                g[src] = 0.0
                touched[0] = src
                ntouch = 1
                bnode[0] = src
                bnext[0] = -1
                head[0] = 0
                ne = 1
        else:
            # the frontier of the kept prefix, as the search had it when it left bucket b0 - 1
            cur = np.int64(g[plist[keep - 1]] * inv_width)
            if remaining > 0:
                # only cells within the costliest arc of b0 can have a neighbour outside the
                # prefix (any cell cheaper than that is in a bucket below b0, so kept)
                i0 = keep
                while i0 > 0 and np.int64(g[plist[i0 - 1]] * inv_width) >= b0 - band:
                    i0 -= 1
                for i in range(i0, keep):
                    u = plist[i]
                    uu = _U(u)
                    gu = g[uu]
                    lm = legal[uu]
                    tu = np.int64(vb[uu])
                    for k in range(nmove):
                        if (lm >> k) & 1:
                            w = _U(u + offsets[_U(k)])
                            if popped[w] != 0:
                                continue
                            nd = gu + table[_U(3 * k + tu + vb[w])]
                            gw = g[w]
                            if nd < gw:
                                if reach[w] == 0:
                                    continue
                                nb = np.int64(nd * inv_width)
                                if gw == np.inf:
                                    touched[_U(ntouch)] = w
                                    ntouch += 1
                                elif np.int64(gw * inv_width) == nb:
                                    g[w] = nd  # its entry is in that bucket already
                                    continue
                                g[w] = nd
                                s2 = _U(nb & ring_mask)
                                bnode[_U(ne)] = w
                                bnext[_U(ne)] = head[s2]
                                head[s2] = ne
                                ne += 1
        count = ne
        # the queue's indices go through unsigned ints (_U): no wraparound code per access
        while count > 0 and remaining > 0:
            slot = _U(cur & ring_mask)
            e = head[slot]
            while e == -1:
                cur += 1
                slot = _U(cur & ring_mask)
                e = head[slot]
            ue = _U(e)
            head[slot] = bnext[ue]
            count -= 1
            u = bnode[ue]
            uu = _U(u)
            if popped[uu] != 0:  # an entry left behind by a cheaper one
                continue
            popped[uu] = 1
            plist[_U(npop)] = u
            npop += 1
            if isstart[uu] == 1:
                isstart[uu] = 2
                remaining -= 1
                if remaining == 0:
                    break
            gu = g[uu]
            lm = legal[uu]
            tu = np.int64(vb[uu])
            for k in range(nmove):
                if (lm >> k) & 1:
                    w = _U(u + offsets[_U(k)])
                    nd = gu + table[_U(3 * k + tu + vb[w])]
                    gw = g[w]
                    if nd < gw:
                        if reach[w] == 0:  # no start beyond w: never worth queueing
                            continue
                        nb = np.int64(nd * inv_width)
                        if gw == np.inf:
                            touched[_U(ntouch)] = w
                            ntouch += 1
                        elif np.int64(gw * inv_width) == nb:
                            g[w] = nd
                            continue
                        g[w] = nd
                        s2 = _U(nb & ring_mask)
                        une = _U(ne)
                        bnode[une] = w
                        bnext[une] = head[s2]
                        head[s2] = ne
                        ne += 1
                        count += 1
        for j in range(j0, j1):
            isstart[starts[j]] = 0
        npopped[ti] = npop
        ntouched[ti] = ntouch
        have[ti] = 1
        for j in range(j0, j1):
            s = starts[j]
            values[j] = g[s] if popped[s] != 0 else np.inf
            k = walk_canonical(g, vb, legal, offsets, table, align, nx, src, s, paths, j * n)
            if k < 0:
                status = -1
                k = 0
            path_len[j] = k
    nsearched = 0
    for ti in range(T):
        nsearched += searched[ti]
        if searched[ti] == 1:
            totals[2] += npopped[ti] - kept_cells[ti]
            totals[3] += kept_cells[ti]
    totals[0] += nsearched
    totals[1] += T - nsearched
    # one output array (see unpack_paths): a single array costs the call one allocation and one
    # conversion to a Python object instead of three
    P = ints[ints.size - 1]
    slots = ints[ints.size - 1 - P : ints.size - 1]
    norms = flt[flt.size - P :]
    total = 0
    for j in range(m):
        total += path_len[j]
    size = 2 + m + 2 * P + m + 1 + total
    if size > out.size:  # pragma: no cover - out_size bounds every path (see __init__)
        out[0] = -2.0
        return -1
    out[0] = status
    out[1] = nsearched
    for j in range(m):
        out[2 + j] = values[j]
    for p in range(P):
        x = values[slots[p]]
        out[2 + m + p] = x
        out[2 + m + P + p] = x / norms[p]
    o = 2 + m + 2 * P
    out[o] = 0.0
    c = 0
    for j in range(m):
        for i in range(path_len[j]):
            out[o + m + 1 + c + i] = paths[j * n + i]
        c += path_len[j]
        out[o + 1 + j] = c
    return size if status == 0 else -1


class PrefixSolver:
    """Values at given start cells and their canonical paths, by Dial's early-exit Dijkstra
    that restarts from the unchanged prefix of its previous search (see the module notes).

    A drop-in for :class:`placement.hj.graph.GoalSolver` (same :meth:`solve`, the same
    values and paths, bit for bit) on plans where most of the plan is settled anyway. One
    search per entry of ``groups``, for all of its starts (never split: Dial's search from a
    target settles its starts in one pass); the outputs follow :attr:`groups`.

    Parameters
    ----------
    plan
        The :class:`~placement.hj.graph.GraphPlan` of the grid.
    groups
        ``[(target_cell, [start_cell, ...]), ...]``: one entry per distinct target.
    eta
        Exposure weight, finite and ``>= 0``; the arcs' cost span must suit Dial's queue
        (``max arc / min arc <= MAX_BUCKET_SPAN / 2``), else ``ValueError``.

    Attributes
    ----------
    searches, reuses : int
        Targets searched (from the target or from a kept prefix) and kept whole.
    kept_cells, settled_cells : int
        Over all searches: the settled cells taken over from the previous search, and the
        cells the searches settled themselves.
    """

    def __init__(self, plan: GraphPlan, groups, eta: float):
        self.plan = plan
        ny, nx = plan.shape
        eta = float(eta)
        if not (math.isfinite(eta) and eta >= 0.0):
            raise ValueError(f"eta must be finite and >= 0, got {eta!r}")
        self.eta = eta
        n = ny * nx
        self.groups = [((int(t[0]), int(t[1])), [(int(a), int(b)) for a, b in ss])
                       for t, ss in groups]  # fmt: skip
        groups = self.groups
        T = len(groups)
        table = arc_cost_table(plan.lengths, eta)
        cmin, cmax = float(table.min()), float(table.max())
        span = 2.0 * cmax / cmin
        if not self.fits(plan, eta):
            raise ValueError(f"PrefixSolver needs max arc / min arc <= {MAX_BUCKET_SPAN // 2}")
        ring = 1 << max(4, int(span + 3.0).bit_length())
        k = plan.offsets.size
        # the cells from which a start can be reached (the graph is symmetric): the search
        # never queues the others
        reach = np.zeros((T, n), np.uint8)
        zero = np.zeros(plan.shape, bool)
        for ti, (_, starts) in enumerate(groups):
            for st in starts:
                if plan.free[st]:
                    d = dijkstra_grid(plan.free, zero, 1.0, plan.h, st, plan.backend)[0]
                    reach[ti] |= np.isfinite(d.reshape(-1))
        targets = [t[0] * nx + t[1] for t, _ in groups]
        ptr = [0]
        flat = []
        for _, starts in groups:
            flat += [s[0] * nx + s[1] for s in starts]
            ptr.append(len(flat))
        m = len(flat)
        self._T, self._m, self._n = T, m, n
        cap = k * n + 2  # one entry per improving relaxation, at most k per settled cell
        self._ints = np.concatenate(
            [
                [k, n, T, m, nx, 1, ring - 1, cap, int(span) + 2],
                plan.offsets,
                targets,
                ptr,
                flat,
                np.zeros(m + 5 * T + 4, np.int64),
            ]
        ).astype(np.int64)
        self._totals = 9 + k + T + T + 1 + m + m + 5 * T
        self._u8 = np.zeros((2 + 2 * T) * n, np.uint8)
        self._u8[2 * n : (2 + T) * n] = reach.ravel()
        self._i32 = np.zeros(n + m * n + 2 * T * n + 2 * cap + ring, np.int32)
        self._flt = np.concatenate(
            [table, plan.align, [2.0 / cmin], np.full(m, np.inf), np.full(T * n, np.inf)]
        )
        self._nints, self._nflt = self._ints.size, self._flt.size
        self._legal = plan.legal
        # a path is a simple path of its start's component (positive arc costs): at most the
        # cells its target's search can reach, so this bounds the paths' part of the output
        self._path_room = int(sum(int(reach[ti].sum()) + 1 for ti in range(T)
                                  for _ in range(ptr[ti + 1] - ptr[ti])))  # fmt: skip
        self.set_pairs(np.arange(m), np.ones(m))

    def set_pairs(self, slots, norms) -> None:
        """Which output each of the caller's pairs reads, and its norm (default: one pair per
        start, in :attr:`groups` order, norm 1).

        :meth:`step_packed` then gives per pair its value ``values[slots[p]]`` and
        ``value / norms[p]``, the evaluator's normalised value. Forgets no search record.
        """
        slots = np.asarray(slots, dtype=np.int64).reshape(-1)
        norms = np.asarray(norms, dtype=np.float64).reshape(-1)
        if slots.size != norms.size or slots.size == 0:
            raise ValueError("slots and norms must be non-empty and of one length")
        if slots.min() < 0 or slots.max() >= self._m:
            raise ValueError(f"slots must lie in [0, {self._m})")
        # the state (search records, counters) lives in the heads, which are kept
        self._ints = np.concatenate([self._ints[: self._nints], slots, [slots.size]])
        self._flt = np.concatenate([self._flt[: self._nflt], norms])
        self._npairs = slots.size
        # where the pairs' values and the path pointers start in a step_packed result
        self.pairs_at = 2 + self._m
        self.paths_at = 2 + self._m + 2 * slots.size
        #: the length of a :meth:`step_packed` result: room for every start's longest path
        self.out_size = self.paths_at + self._m + 1 + self._path_room

    @property
    def n_starts(self) -> int:
        """How many starts the solver answers for (``m``: the entries of :attr:`groups`)."""
        return self._m

    @staticmethod
    def fits(plan: GraphPlan, eta: float) -> bool:
        """Whether the plan's arc costs suit Dial's queue (the solver can be built)."""
        table = arc_cost_table(plan.lengths, float(eta))
        return 2.0 * float(table.max()) / float(table.min()) <= MAX_BUCKET_SPAN

    # the counters live in the kernel's state: no per-call Python work
    @property
    def searches(self) -> int:
        return int(self._ints[self._totals])

    @property
    def reuses(self) -> int:
        return int(self._ints[self._totals + 1])

    @property
    def settled_cells(self) -> int:
        return int(self._ints[self._totals + 2])

    @property
    def kept_cells(self) -> int:
        return int(self._ints[self._totals + 3])

    def solve(self, v, *, reuse: bool = True):
        """As :meth:`placement.hj.graph.GoalSolver.solve`: ``(values, paths, ptr)``."""
        if not v.flags.writeable:  # one compiled specialisation (step writes the union)
            v = v.copy()
        # the reuse flag stays 1 between calls (step does not set it)
        self._ints[5] = 1 if reuse else 0
        out = np.empty(self.out_size)
        try:
            _prefix_kernel(
                self._legal, v.reshape(-1).view(np.uint8), self._u8, self._i32, self._flt,
                self._ints, _NO_COUNTS, _NO_MASK, _NO_MASK, out,
            )  # fmt: skip
        finally:
            self._ints[5] = 1
        return self._split(out)

    def step(self, counts, union, old, new):
        """One camera's scope replaced, then :meth:`solve` (with reuse) on the new union.

        ``counts`` (int32) and ``union`` (its bool array viewed as uint8) are the flat
        arrays of a :class:`~placement.coverage.Coverage`, updated in place: ``old`` (a scope
        it holds) removed and ``new`` added, both C-contiguous bool ``(ny, nx)`` (``(0, 0)``:
        no change).
        The evaluator's annealing step: one compiled call instead of two.
        """
        return self._split(self.step_packed(counts, union, old, new))

    def step_packed(self, counts, union, old, new) -> np.ndarray:
        """:meth:`step`'s result as the kernel gives it, one float64 array (the hot path):
        ``[status, searched, values (m), pair values (P), pair values / norms (P), pointers
        (m + 1), paths]``, the pairs those of :meth:`set_pairs`, in an array of
        :attr:`out_size` entries whose tail past the paths is not written; :meth:`paths_of`
        reads the paths. Raises ``RuntimeError`` if a walk failed (a label not exact:
        never)."""
        out = np.empty(self.out_size)
        args = (self._legal, union, self._u8, self._i32, self._flt, self._ints, counts, old, new)
        if _prefix_kernel(*args, out) < 0:  # pragma: no cover - a label not exact
            raise RuntimeError("canonical path walk failed: a value is not exact")
        return out

    def paths_of(self, out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(paths, ptr)`` of a :meth:`step_packed` result, as :meth:`solve` gives them."""
        return unpack_paths(out, self.paths_at, self._m)

    def _split(self, out):
        if out[0] < 0:  # pragma: no cover - would mean a label was not exact
            raise RuntimeError("canonical path walk failed: a value is not exact")
        flat, ptr = self.paths_of(out)
        return out[2 : 2 + self._m].copy(), flat, ptr


def unpack_paths(out: np.ndarray, at: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``(paths, ptr)`` (int32 flat cells, int64 pointers) of a packed kernel output whose
    ``m + 1`` path pointers start at ``at`` (see :meth:`PrefixSolver.step_packed`); the
    entries past the last path are ignored."""
    ptr = out[at : at + m + 1].astype(np.int64)
    return out[at + m + 1 : at + m + 1 + ptr[m]].astype(np.int32), ptr


_NO_COUNTS = np.zeros(0, np.int32)
_NO_MASK = np.zeros((0, 0), np.bool_)
