"""Quadrature on the wheel–soil contact arc.

Measure the arc by d = θf − θ ∈ [0, D], D = θf − θr. The integrands of eqs. (10)–(11) are
smooth except at four kinds of points:

- d = 0 (entry): σ carries (cos θ − cos θf)^n ~ d^n, an algebraic endpoint singularity;
- d = D (exit): through the equivalent angle θe of eq. (8), σ ~ (D − d)^n;
- d = θf − θm: the two branches of eq. (9) meet with a kink;
- up to two points where the shear displacement j of eq. (4) changes sign (only when
  skidding): the odd Janosi–Hanamoto law (1 − e^(−|j|/K)) sign j has a jump in its second
  derivative there.

For non-integer n plain Gauss–Legendre converges only algebraically (16 nodes: ~4e-5 relative
error in Fx at n = 0.5), and a kink inside a piece caps it at O(N^-3). We split [0, D] at
the three interior break points into four sub-pieces: the first holds the entry singularity and
the last the exit singularity, each integrated with Gauss–Legendre after the substitution
u = t^q from its singular end (the singularity u^n becomes t^(q(n+1)−1) × smooth); the middle
ones are smooth inside and take plain Gauss–Legendre. A sign change that does not occur is
replaced by a plain split inside the rear part, so the exit singularity stays in the last piece.
The nodes do not depend on n, so n stays a traced, differentiable parameter, and splitting at
the break points needs no derivative of their location: the integrand is continuous there.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class Quadrature:
    """Static quadrature setting (changing it recompiles).

    **Arguments:**

    - `order`: Gauss–Legendre nodes in each of the four sub-pieces of the contact arc.
    - `power`: exponent q of the end-clustering substitution.

    The default (order 32) reaches ≤ 1e-10 relative error in Fx, Fz and T for n in
    [0.2, 1.6], drive and skid; `FAST_QUADRATURE` (order 12: 48 nodes instead of 128) ≤ 1e-8
    there, at about half the cost of a solve (measured in `tests/test_misc.py` and
    `benchmarks/bench_bekker_wong.py`); `FLOAT32_QUADRATURE` (order 8) is float32's rule:
    no larger error than the others in float32, where rounding dominates.
    """

    order: int = 32
    power: int = 4

    def __post_init__(self):
        if int(self.order) != self.order or self.order < 2:
            raise ValueError(f"Quadrature.order must be an integer >= 2, got {self.order!r}")
        if int(self.power) != self.power or self.power < 1:
            raise ValueError(f"Quadrature.power must be an integer >= 1, got {self.power!r}")

    def nodes(self):
        """Nodes u ∈ (0, 1) and weights for ∫_0^1 f(u) du, as float64 NumPy arrays of shape
        (2, order): row 0 clustered at u = 0 (for a singular end), row 1 plain Gauss–Legendre."""
        return _nodes(int(self.order), int(self.power))


@functools.cache
def _nodes(order: int, power: int):
    """(u, w) of the end-clustered rule u = t^q (clustered at u = 0) and of plain
    Gauss–Legendre, both on [0, 1], stacked as arrays of shape (2, order)."""
    t, w = np.polynomial.legendre.leggauss(order)
    t = 0.5 * (t + 1.0)
    w = 0.5 * w
    u = np.stack([t**power, t])
    wu = np.stack([w * power * t ** (power - 1), w])
    u.setflags(write=False)
    wu.setflags(write=False)
    return u, wu


#: the default rule: ≤ 1e-10 relative error in the forces for n in [0.2, 1.6], drive and skid
DEFAULT_QUADRATURE = Quadrature()
#: the fast rule: ≤ 1e-8 relative error there (the accuracy of most measurements is 1e-2)
FAST_QUADRATURE = Quadrature(order=12)
#: the float32 rule (order 8, 32 nodes): in float32 every rule's error is float32's rounding
#: (1e-6–1e-5 relative in the forces, the same at orders 8–32: tests/test_misc.py), so the
#: smallest rule whose float64 error stays below that rounding is float32's choice; in float64
#: it is ~1e-6 off (use the default or the fast rule there)
FLOAT32_QUADRATURE = Quadrature(order=8)
