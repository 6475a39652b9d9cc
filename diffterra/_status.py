"""The one status enum of diffterra's solves."""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Outcome of a solve, as stored (int32 arrays, one code per entry) in `Solution.status`
    and `SlipResult.status`: compare with the members (`sol.status == dt.Status.CONVERGED`);
    `Status(int(code)).message` reads one. Failure is data under `jit`; outside it `throw=True`
    turns it into a `DiffterraError`.

    - CONVERGED: the solve met its tolerance (a slip search: the requested pull lies in range).
    - OVER_CAPACITY: no sinkage below the wheel radius carries the load (Fz(z = r) < W).
    - MAX_ITERATIONS: the iteration limit came first.
    - STALLED: the tolerance is below what the quadrature's rounding resolves; the sinkage
      is the closest the solve reached (see `residual`).
    - PULL_ABOVE_MAXIMUM: a slip search's requested drawbar pull exceeds the maximum.
    - PULL_BELOW_MINIMUM: it is below the pull at the lowest slip searched.
    """

    CONVERGED = 0
    OVER_CAPACITY = 1
    MAX_ITERATIONS = 2
    STALLED = 3
    PULL_ABOVE_MAXIMUM = 4
    PULL_BELOW_MINIMUM = 5

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.CONVERGED: "converged",
    Status.OVER_CAPACITY: "load exceeds what the soil carries at sinkage = wheel radius",
    Status.MAX_ITERATIONS: "sinkage solve hit the iteration limit",
    Status.STALLED: "rtol below what the quadrature's rounding resolves: the solve stopped at "
                    "the closest sinkage it reached (see `residual`)",
    Status.PULL_ABOVE_MAXIMUM: "requested drawbar pull above the maximum drawbar pull",
    Status.PULL_BELOW_MINIMUM: "requested drawbar pull below the pull at the lowest slip "
                               "searched",
}
