"""World dynamics without I/O: target motion with periodic position reports, and seeded link fading.

Fading per link is log-normal shadowing in dB, a first-order Gauss–Markov process
x_{k+1} = ρ x_k + √(1−ρ²) σ w_k with ρ = exp(−T_S/τ), from a generator seeded by (scenario seed,
link name), plus scheduled deep fades (extra dB over a time window). Same seed → same fades.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uavrelay.limits import link_name

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TargetTrack:
    """A target moving at constant velocity; its position is reported every report_period_s (0: always)."""

    name: str
    start_enu_m: tuple[float, float, float]
    velocity_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    report_period_s: float = 0.0

    def true_pos(self, t_s: float) -> FloatArray:
        """True position (ENU m) at t_s."""
        return np.asarray(self.start_enu_m, dtype=np.float64) + t_s * np.asarray(self.velocity_enu_mps)

    def reported_pos(self, t_s: float) -> FloatArray:
        """The position the system knows at t_s: the last report, refreshed every report_period_s."""
        if self.report_period_s <= 0:
            return self.true_pos(t_s)
        return self.true_pos(math.floor(t_s / self.report_period_s + 1e-9) * self.report_period_s)


@dataclass(frozen=True)
class DeepFade:
    """Extra loss depth_db on the link between nodes a and b during [t_s, t_s + duration_s)."""

    a: str
    b: str
    t_s: float
    duration_s: float
    depth_db: float

    def active(self, t_s: float) -> bool:
        """True while the fade is on."""
        return self.t_s <= t_s < self.t_s + self.duration_s


def _stable_seed(seed: int, name: str) -> list[int]:
    """A generator seed from the scenario seed and a name (stable across runs and platforms)."""
    digest = hashlib.sha256(name.encode()).digest()
    return [int(seed), int.from_bytes(digest[:8], "little")]


@dataclass
class Fading:
    """Shadowing (σ dB, correlation time τ s) of every link, plus deep fades; advanced tick by tick."""

    seed: int
    sigma_db: float
    correlation_time_s: float
    tick_s: float
    deep_fades: tuple[DeepFade, ...] = ()
    _state: dict[str, float] = field(default_factory=dict)
    _rng: dict[str, np.random.Generator] = field(default_factory=dict)
    _k: dict[str, int] = field(default_factory=dict)

    def _rho(self) -> float:
        """Correlation between successive ticks."""
        return math.exp(-self.tick_s / self.correlation_time_s) if self.correlation_time_s > 0 else 0.0

    def shadowing_db(self, a: str, b: str, k: int) -> float:
        """Shadowing of link a–b at tick k (deterministic in seed, link and k; ticks asked in order)."""
        name = link_name(a, b)
        if self.sigma_db <= 0:
            return 0.0
        if name not in self._rng:
            self._rng[name] = np.random.default_rng(_stable_seed(self.seed, name))
            self._state[name] = float(self._rng[name].normal(0.0, self.sigma_db))
            self._k[name] = 0
        rho = self._rho()
        while self._k[name] < k:
            w = float(self._rng[name].normal())
            self._state[name] = rho * self._state[name] + math.sqrt(1 - rho * rho) * self.sigma_db * w
            self._k[name] += 1
        return self._state[name]

    def deep_db(self, a: str, b: str, t_s: float) -> float:
        """Sum of the deep fades on link a–b active at t_s."""
        name = link_name(a, b)
        return sum(f.depth_db for f in self.deep_fades if link_name(f.a, f.b) == name and f.active(t_s))

    def fade_db(self, a: str, b: str, k: int) -> float:
        """Total extra loss of link a–b at tick k (dB)."""
        return self.shadowing_db(a, b, k) + self.deep_db(a, b, k * self.tick_s)
