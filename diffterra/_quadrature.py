"""Quadrature on the two pieces of the wheel–soil contact arc.

The normal stress of eq. (9) carries the factor (cos θ − cos θf)^n, which behaves like
(θf − θ)^n at the entry angle and, through the equivalent angle θe of eq. (8), like (θ − θr)^n
at the exit angle. For non-integer n that is an algebraic endpoint singularity, and plain
Gauss–Legendre converges only algebraically (16 nodes: ~4e-5 relative error in Fx at n = 0.5).

We integrate each piece in a variable u ∈ [0, 1] that is zero at the singular end and substitute
u = t^q, dθ ∝ q t^(q−1) dt, then apply Gauss–Legendre in t. The integrand becomes
t^(q(n+1)−1) × (smooth), smooth enough for Gauss–Legendre to converge quickly for every n > 0,
with nodes that do not depend on n (so n stays a traced, differentiable parameter).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class Quadrature:
    """Static quadrature setting (changing it recompiles).

    **Arguments:**

    - `order`: Gauss–Legendre nodes per piece of the contact arc ([θm, θf] and [θr, θm]).
    - `power`: exponent q of the substitution u = t^q that removes the endpoint singularity.
    - `block`: nodes evaluated per fused pass (the rest is a `lax.scan` over blocks); `None`
      unrolls all nodes (fastest single evaluation, slowest compile). Must divide `order`.

    The default reaches ≤ 1e-10 relative error in Fx, Fz and T for n in [0.2, 1.6]
    (measured in `tests/test_quadrature.py` and `benchmarks/bench_bekker_wong.py`).
    """

    order: int = 36
    power: int = 4
    block: int | None = 4

    def __post_init__(self):
        if int(self.order) != self.order or self.order < 2:
            raise ValueError(f"Quadrature.order must be an integer >= 2, got {self.order!r}")
        if int(self.power) != self.power or self.power < 1:
            raise ValueError(f"Quadrature.power must be an integer >= 1, got {self.power!r}")
        if self.block is not None and (self.block < 1 or self.order % self.block):
            raise ValueError(f"Quadrature.block must divide order={self.order}, got {self.block!r}")

    @property
    def block_size(self) -> int:
        return int(self.order if self.block is None else self.block)

    def nodes(self):
        """Nodes u ∈ (0, 1) and weights for ∫_0^1 f(u) du, as float64 NumPy arrays."""
        return _nodes(int(self.order), int(self.power))


@functools.lru_cache(maxsize=None)
def _nodes(order: int, power: int):
    t, w = np.polynomial.legendre.leggauss(order)
    t = 0.5 * (t + 1.0)
    w = 0.5 * w
    u = t**power
    wu = w * power * t ** (power - 1)
    u.setflags(write=False)
    wu.setflags(write=False)
    return u, wu


DEFAULT_QUADRATURE = Quadrature()
