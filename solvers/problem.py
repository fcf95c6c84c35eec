"""What a solver sees: a ``Problem`` couples an evaluator with a search space and a count."""

from __future__ import annotations

from typing import Any

import numpy as np

from placement.camera import Camera, Layout, as_layout
from placement.errors import PlacementInputError

__all__ = ["Problem"]


class Problem:
    """An evaluator coupled with a search space: what a solver sees.

    Parameters
    ----------
    evaluator
        A ``placement.objective.Evaluator`` (or anything with its interface).
    count
        Number of cameras to place (beside the scenario's fixed ones).
    space
        ``"continuous"`` (poses by the mount rule) or ``"candidates"`` (docs/model.md §7 set).
    candidates
        The candidate set; ``None`` generates it from the scenario (docs/model.md §7) when needed.
    mount
        ``"free"`` or ``"walls"``; ``None`` takes ``scenario.placement.mount``.

    Notes
    -----
    Solvers that need a candidate set (``greedy``, ``milp``) use ``problem.candidates``
    whatever ``space`` says; ``space`` only decides how stochastic searches draw poses.
    """

    SPACES = ("continuous", "candidates")

    def __init__(
        self,
        evaluator: Any,
        *,
        count: int,
        space: str = "continuous",
        candidates: tuple[Camera, ...] | None = None,
        mount: str | None = None,
    ):
        from .space import ContinuousSpace  # space.py holds the geometry

        if space not in self.SPACES:
            raise PlacementInputError(
                f"unknown search space {space!r}; valid: {', '.join(self.SPACES)}"
            )
        if isinstance(count, bool) or not isinstance(count, int | np.integer):
            raise PlacementInputError(f"count must be a whole number, got {count!r}")
        if count < 0:
            raise PlacementInputError(f"count must be >= 0 cameras, got {count}")
        self.evaluator = evaluator
        self.count = int(count)
        scenario = evaluator.scenario
        self.mount = scenario.placement.mount if mount is None else mount
        if self.mount not in ("free", "walls"):
            raise PlacementInputError(f"unknown mount {self.mount!r}; valid: free, walls")
        self.space_name = space
        self._candidates = None if candidates is None else as_layout(candidates)
        # exact solvers may regenerate generated candidates (e.g. heading-exact), never given ones
        self.candidates_given = candidates is not None
        self._candidate_space = None
        self._continuous_space = None
        if space == "candidates":
            self.space = self.candidate_space
            if self.count > self.space.size:
                raise PlacementInputError(
                    f"cannot place {self.count} cameras: only {self.space.size} candidates"
                )
        else:
            self._continuous_space = ContinuousSpace(scenario, mount=self.mount)
            self.space = self._continuous_space
            if self.count > self.space.n_positions:
                raise PlacementInputError(
                    f"cannot place {self.count} cameras: only {self.space.n_positions} "
                    f"mount positions ({self.mount})"
                )

    @classmethod
    def from_scenario(
        cls,
        scenario: Any,
        *,
        count: int | None = None,
        backend: str | None = None,
        space: str = "continuous",
        mount: str | None = None,
    ) -> Problem:
        """Build the evaluator and the problem from a ``Scenario``.

        ``count=None`` takes ``scenario.placement.count``; ``backend=None`` the scenario's.
        """
        from placement.objective import Evaluator  # lazy: the evaluation layer is heavy

        if count is None:
            count = scenario.placement.count
        return cls(Evaluator(scenario, backend=backend), count=count, space=space, mount=mount)

    # ---------------------------------------------------------------- views
    @property
    def scenario(self) -> Any:
        return self.evaluator.scenario

    @property
    def candidates(self) -> Layout:
        """The candidate set (explicit or generated, docs/model.md §7), built on first use."""
        if self._candidates is None:
            from .space import generate_candidates

            self._candidates = generate_candidates(self.scenario)
        return self._candidates

    @property
    def candidate_space(self) -> Any:
        """A ``CandidateSpace`` over ``candidates`` (built on first use)."""
        if self._candidate_space is None:
            from .space import CandidateSpace

            self._candidate_space = CandidateSpace(self.scenario, self.candidates, self.evaluator)
        return self._candidate_space

    def with_count(self, count: int) -> Problem:
        """The same evaluator and space with another camera count."""
        p = Problem(
            self.evaluator,
            count=count,
            space=self.space_name,
            candidates=self._candidates,
            mount=self.mount,
        )
        p.candidates_given = self.candidates_given
        return p

    def __repr__(self) -> str:
        return (
            f"Problem(scenario={getattr(self.scenario, 'name', '?')!r}, count={self.count}, "
            f"space={self.space_name!r}, mount={self.mount!r})"
        )
