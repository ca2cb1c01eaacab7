"""Random draws the generator needs beyond uniform numbers, built from uniforms and ``exactmath``.

numpy's ``Generator.poisson`` and ``Generator.normal`` call the C library's ``exp`` / ``log`` on some
paths; these use only ``Generator.random`` and IEEE basic operations, so a draw is the same on every CPU.
"""

from __future__ import annotations

import numpy as np

from reliocc.data.synthetic import exactmath as em

__all__ = ["poisson", "normal"]


def poisson(rng: np.random.Generator, lam: float) -> int:
    """A Poisson count of mean ``lam`` (< 50) by multiplying uniforms (Knuth)."""
    if lam <= 0:
        return 0
    limit = float(em.exp(-min(float(lam), 50.0)))
    k, p = 0, float(rng.random())
    while p > limit:
        k += 1
        p *= float(rng.random())
    return k


def normal(rng: np.random.Generator, sigma: float, mean: float = 0.0) -> float:
    """A normal draw (Box-Muller from two uniforms)."""
    u1 = 1.0 - float(rng.random())   # (0, 1]
    u2 = float(rng.random())
    r = float(np.sqrt(-2.0 * float(em.log(u1))))
    return mean + sigma * r * float(em.cos(2.0 * em.PI * u2))
