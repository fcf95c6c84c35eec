"""Temperature schedules for annealing, the Metropolis rule and the T0 calibration."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from placement.errors import PlacementInputError

__all__ = [
    "SCHEDULES",
    "Adaptive",
    "Constant",
    "Geometric",
    "Linear",
    "Logarithmic",
    "LundyMees",
    "Schedule",
    "acceptance_probability",
    "calibrate_t0",
    "make_schedule",
    "metropolis",
]


def acceptance_probability(delta: float, temperature: float, log_ratio: float = 0.0) -> float:
    """Metropolis-Hastings acceptance for *maximisation*: ``min(1, exp(delta/T) * ratio)``.

    Parameters
    ----------
    delta
        ``f_new - f_old`` (positive is better).
    temperature
        ``T >= 0``. At ``T = 0`` a move is accepted only when it is not worse
        (``delta >= 0``); the proposal ratio is then irrelevant.
    log_ratio
        ``log(q(new -> old) / q(old -> new))``, the Hastings (or reversible-jump) proposal
        ratio; ``0`` for symmetric proposals.
    """
    if temperature <= 0.0:
        return 1.0 if delta >= 0.0 else 0.0
    a = delta / temperature + log_ratio
    return 1.0 if a >= 0.0 else math.exp(a)


def metropolis(
    delta: float, temperature: float, rng: np.random.Generator, log_ratio: float = 0.0
) -> bool:
    """Draw the accept/reject decision (one uniform from ``rng`` unless the move is sure)."""
    p = acceptance_probability(delta, temperature, log_ratio)
    if p >= 1.0:
        return True
    if p <= 0.0:
        return False
    return bool(rng.random() < p)


def calibrate_t0(worsening: Sequence[float], accept0: float, fallback: float) -> float:
    """``T0`` with which the average worsening move is accepted with probability ``accept0``.

    ``T0 = -mean(|dJ|) / log(accept0)`` over the worsening differences seen in a short random
    walk; ``fallback`` when none was seen (a flat landscape so far).
    """
    if not 0.0 < accept0 < 1.0:
        raise PlacementInputError(f"accept0 must lie in (0, 1), got {accept0!r}")
    d = np.abs(np.asarray([w for w in worsening if w != 0.0], dtype=float))
    if d.size == 0 or not np.all(np.isfinite(d)):
        return float(fallback)
    return float(-d.mean() / math.log(accept0))


class Schedule:
    """A temperature for each step ``k = 0 .. n_steps - 1``.

    Call ``temperature(k)`` before step ``k``'s decision and ``observe(accepted)`` after it
    (only the adaptive schedule uses the latter).
    """

    name = ""

    def __init__(self, *, t0: float, t_final: float, n_steps: int):
        if not (math.isfinite(t0) and t0 >= 0.0):
            raise PlacementInputError(f"t0 must be finite and >= 0, got {t0!r}")
        if not (math.isfinite(t_final) and t_final >= 0.0):
            raise PlacementInputError(f"t_final must be finite and >= 0, got {t_final!r}")
        self.t0 = float(t0)
        self.t_final = float(t_final)
        self.n_steps = max(1, int(n_steps))

    def temperature(self, k: int) -> float:
        raise NotImplementedError

    def observe(self, accepted: bool) -> None:
        """Feedback after a decision (ignored except by ``Adaptive``)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(t0={self.t0:g}, t_final={self.t_final:g}, n={self.n_steps})"


class Linear(Schedule):
    """The paper's ``T_k = max(0, T0 (1 - (k+1)/K))``: the last step is at ``T = 0``."""

    name = "linear"

    def temperature(self, k: int) -> float:
        return max(0.0, self.t0 * (1.0 - (k + 1) / self.n_steps))


class Geometric(Schedule):
    """``T_k = T0 alpha^k`` with ``alpha = (T_f/T0)^(1/K)``."""

    name = "geometric"

    def __init__(self, *, t0: float, t_final: float, n_steps: int):
        super().__init__(t0=t0, t_final=t_final, n_steps=n_steps)
        if self.t0 > 0.0 and self.t_final > 0.0:
            self.alpha = (self.t_final / self.t0) ** (1.0 / self.n_steps)
        else:
            self.alpha = 0.0

    def temperature(self, k: int) -> float:
        return self.t0 * self.alpha**k if self.alpha > 0.0 else (self.t0 if k == 0 else 0.0)


class LundyMees(Schedule):
    """``T_{k+1} = T_k / (1 + beta T_k)``, i.e. ``T_k = T0 / (1 + k beta T0)``.

    ``beta = (T0 - T_f) / (K T0 T_f)``, so that ``T_K = T_f``.
    """

    name = "lundy_mees"

    def __init__(self, *, t0: float, t_final: float, n_steps: int):
        super().__init__(t0=t0, t_final=t_final, n_steps=n_steps)
        if self.t0 > 0.0 and self.t_final > 0.0:
            self.beta = max(0.0, (self.t0 - self.t_final) / (self.n_steps * self.t0 * self.t_final))
        else:
            self.beta = math.inf

    def temperature(self, k: int) -> float:
        if math.isinf(self.beta):
            return self.t0 if k == 0 else 0.0
        return self.t0 / (1.0 + k * self.beta * self.t0)


class Logarithmic(Schedule):
    """Hajek's ``T_k = c / log(k + 2)`` with ``c = T0 log 2`` (so ``T_0 = T0``).

    Converges in probability to the global optima when ``c`` is at least the depth of the
    deepest non-global local optimum, but far too slowly for a practical budget; ``t_final``
    is ignored.
    """

    name = "logarithmic"

    def temperature(self, k: int) -> float:
        return self.t0 * math.log(2.0) / math.log(k + 2.0)


class Constant(Schedule):
    """``T_k = T0``: a Metropolis sampler, not an optimiser (used to check stationarity)."""

    name = "constant"

    def temperature(self, k: int) -> float:
        return self.t0


class Adaptive(Schedule):
    """Steer the acceptance rate towards a target that falls linearly over the run.

    Target ``rho_k = accept0 + (accept_final - accept0) k / K``; after each decision
    ``T <- T exp(gain (rho_k - a_k))`` with ``a_k = 1`` if accepted else ``0`` (a
    Robbins-Monro step: the long-run acceptance rate tracks ``rho``). ``T`` is floored at
    ``t_final``.
    """

    name = "adaptive"

    def __init__(
        self,
        *,
        t0: float,
        t_final: float,
        n_steps: int,
        accept0: float = 0.8,
        accept_final: float = 0.02,
        gain: float = 0.05,
    ):
        super().__init__(t0=t0, t_final=t_final, n_steps=n_steps)
        if not (0.0 <= accept_final <= 1.0 and 0.0 <= accept0 <= 1.0):
            raise PlacementInputError("adaptive acceptance targets must lie in [0, 1]")
        self.accept0 = float(accept0)
        self.accept_final = float(accept_final)
        self.gain = float(gain)
        self._T = self.t0
        self._k = 0

    def target(self, k: int) -> float:
        return self.accept0 + (self.accept_final - self.accept0) * min(1.0, k / self.n_steps)

    def temperature(self, k: int) -> float:
        self._k = k
        return self._T

    def observe(self, accepted: bool) -> None:
        rho = self.target(self._k)
        self._T = max(self.t_final, self._T * math.exp(self.gain * (rho - float(accepted))))


SCHEDULES = {
    cls.name: cls for cls in (Linear, Geometric, LundyMees, Logarithmic, Adaptive, Constant)
}


def make_schedule(
    name: str, *, t0: float, t_final: float, n_steps: int, accept0: float = 0.8
) -> Schedule:
    """Build a schedule by name (see ``SCHEDULES``); ``accept0`` seeds the adaptive target."""
    try:
        cls = SCHEDULES[name]
    except KeyError:
        raise PlacementInputError(
            f"unknown schedule {name!r}; valid: {', '.join(SCHEDULES)}"
        ) from None
    if cls is Adaptive:
        return Adaptive(t0=t0, t_final=t_final, n_steps=n_steps, accept0=accept0)
    return cls(t0=t0, t_final=t_final, n_steps=n_steps)
