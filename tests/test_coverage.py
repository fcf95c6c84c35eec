"""Tests of placement.coverage: counts, union, round trips and refusals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from placement.camera import Camera
from placement.coverage import Coverage
from placement.grid import Grid
from placement.visibility import ScopeCache


def random_masks(rng, k, shape=(5, 7)):
    return [rng.random(shape) < rng.uniform(0.1, 0.9) for _ in range(k)]


def test_counts_union_and_round_trip():
    rng = np.random.default_rng(0)
    masks = random_masks(rng, 6)
    cov = Coverage((5, 7))
    assert cov.counts.dtype == np.int32 and not cov.counts.any() and not cov.union.any()
    for m in masks:
        cov.add(m)
    assert np.array_equal(cov.counts, np.sum(masks, axis=0))
    assert np.array_equal(cov.union, np.logical_or.reduce(masks))
    assert cov.union.dtype == np.bool_ and cov.n_cameras == 6
    # Remove in another order: back to zero.
    for k in (3, 0, 5, 1, 4, 2):
        cov.remove(masks[k])
    assert not cov.counts.any() and cov.n_cameras == 0


def test_move_one_camera_equals_rebuild():
    rng = np.random.default_rng(1)
    masks = random_masks(rng, 5)
    cov = Coverage.from_masks(masks, (5, 7))
    new = rng.random((5, 7)) < 0.5
    cov.move(masks[2], new)
    masks[2] = new
    assert np.array_equal(cov.counts, Coverage.from_masks(masks, (5, 7)).counts)
    assert np.array_equal(cov.union, np.logical_or.reduce(masks))
    assert cov.n_cameras == 5


def test_replace_trusted_equals_a_rebuild_over_many_swaps():
    # one branch-free pass over the plan: counts and union as a rebuild from the masks, also
    # where the scopes overlap, swap with themselves or leave a cell at two views
    rng = np.random.default_rng(7)
    shape = (9, 13)
    masks = random_masks(rng, 4, shape)
    cov = Coverage.from_masks(masks, shape)
    for _ in range(200):
        i = int(rng.integers(len(masks)))
        new = masks[int(rng.integers(len(masks)))] if rng.random() < 0.2 else (
            rng.random(shape) < rng.uniform(0.0, 0.9)
        )
        cov.replace_trusted(masks[i], np.ascontiguousarray(new))
        masks[i] = new
        ref = Coverage.from_masks(masks, shape)
        assert np.array_equal(cov.counts, ref.counts)
        assert np.array_equal(cov.union, ref.counts > 0)
    assert cov.n_cameras == 4


def test_remove_refuses_negative_and_changes_nothing():
    a = np.zeros((2, 3), dtype=bool)
    a[0, 1] = True
    b = np.zeros((2, 3), dtype=bool)
    b[1, 2] = True
    cov = Coverage.from_masks([a], (2, 3))
    before = cov.counts.copy()
    with pytest.raises(ValueError, match="negative"):
        cov.remove(a | b)
    with pytest.raises(ValueError, match="negative"):
        cov.move(b, a)
    assert np.array_equal(cov.counts, before) and cov.n_cameras == 1
    cov.remove(a)
    with pytest.raises(ValueError):
        cov.remove(a)


def test_counts_is_read_only_live_view_and_copy_is_independent():
    cov = Coverage((2, 2))
    view = cov.counts
    with pytest.raises(ValueError):
        view[0, 0] = 5
    m = np.array([[True, False], [False, True]])
    cov.add(m)
    assert view[0, 0] == 1  # the view follows updates
    other = cov.copy()
    other.add(m)
    assert cov.counts[0, 0] == 1 and other.counts[0, 0] == 2
    other.remove(m)
    other.remove(m)
    assert cov.counts[1, 1] == 1 and not other.counts.any()
    with pytest.raises(ValueError):
        other.counts[0, 0] = 1


def test_rejects_bad_masks_and_shapes():
    cov = Coverage((3, 4))
    with pytest.raises(ValueError, match="shape"):
        cov.add(np.zeros((4, 3), dtype=bool))
    with pytest.raises(TypeError):
        cov.add(np.zeros((3, 4), dtype=float))
    with pytest.raises(ValueError):
        Coverage((0, 4))
    with pytest.raises(ValueError):
        Coverage((3,))
    empty = Coverage.from_masks([], (3, 4))
    assert empty.counts.shape == (3, 4) and not empty.union.any()


def test_accepts_read_only_scopes_from_the_cache():
    grid = Grid.from_extent(0.0, 4.0, 0.0, 3.0, 1.0)
    free = np.ones(grid.shape, dtype=bool)
    free[1, 2] = False
    opaque = ~free
    cache = ScopeCache(grid, opaque, free)
    cams = [Camera(0.5, 0.5, 0.0, 360.0), Camera(3.5, 2.5, 180.0, 90.0, 2.0)]
    cov = Coverage.from_masks([cache.get(c) for c in cams], grid.shape)
    assert np.array_equal(cov.union, cache.get(cams[0]) | cache.get(cams[1]))
    assert not cov.union[1, 2]  # a blocked cell is in nobody's scope


@settings(max_examples=80, deadline=None)
@given(
    ops=st.lists(st.tuples(st.booleans(), st.integers(0, 5)), max_size=40),
    seed=st.integers(0, 2**31),
)
def test_random_add_remove_sequence_matches_multiset(ops, seed):
    """Any add/remove sequence: counts equal the sum over the multiset of masks held."""
    rng = np.random.default_rng(seed)
    pool = random_masks(rng, 6, shape=(3, 4))
    held: list[int] = []
    cov = Coverage((3, 4))
    for is_add, k in ops:
        if is_add:
            cov.add(pool[k])
            held.append(k)
        elif k in held:
            cov.remove(pool[k])
            held.remove(k)
        else:
            want = np.sum([pool[i] for i in held], axis=0) if held else np.zeros((3, 4))
            if np.any(want < pool[k]):
                with pytest.raises(ValueError):
                    cov.remove(pool[k])
        want = np.sum([pool[i] for i in held], axis=0) if held else np.zeros((3, 4), int)
        assert np.array_equal(cov.counts, want)
        assert np.array_equal(cov.union, want > 0)
    assert cov.n_cameras == len(held)
