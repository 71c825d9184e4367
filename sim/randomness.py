"""Random draws for the per-tick physics, fetched from a numpy Generator in blocks (a scalar
Generator call costs about a microsecond; the sim makes several per 2 ms tick)."""

from __future__ import annotations

import numpy as np

BLOCK = 4096


class RandomStream:
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._normal: list[float] = []
        self._uniform: list[float] = []

    def normal(self) -> float:
        """One standard normal draw."""
        if not self._normal:
            self._normal = self.rng.standard_normal(BLOCK).tolist()
        return self._normal.pop()

    def uniform(self) -> float:
        """One draw uniform in [0, 1)."""
        if not self._uniform:
            self._uniform = self.rng.random(BLOCK).tolist()
        return self._uniform.pop()
