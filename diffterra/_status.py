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
    - The image path's reasons to exclude a frame (`vision.ImageAngles.status`; the paper
      excludes a frame whose tire circle fails its RMSE gate): NO_SOIL_REGION,
      NO_TIRE_DISK, TIRE_NOT_CIRCULAR, NO_CONTACT_AHEAD, NO_LOADED_RIM, NO_HIGH_STRESS,
      POINTS_OUT_OF_ORDER (`ImageAngles.reason` has the figures).
    - An SPH run's failure flags (`sph.SPHError.statuses`, `sph.FLAGS`): NEIGHBOUR_OVERFLOW,
      NON_FINITE, LEFT_DOMAIN, RUNAWAY_VELOCITY, SKIN_EXCEEDED.
    """

    CONVERGED = 0
    OVER_CAPACITY = 1
    MAX_ITERATIONS = 2
    STALLED = 3
    PULL_ABOVE_MAXIMUM = 4
    PULL_BELOW_MINIMUM = 5
    NO_SOIL_REGION = 10
    NO_TIRE_DISK = 11
    TIRE_NOT_CIRCULAR = 12
    NO_CONTACT_AHEAD = 13
    NO_LOADED_RIM = 14
    NO_HIGH_STRESS = 15
    POINTS_OUT_OF_ORDER = 16
    NEIGHBOUR_OVERFLOW = 20
    NON_FINITE = 21
    LEFT_DOMAIN = 22
    RUNAWAY_VELOCITY = 23
    SKIN_EXCEEDED = 24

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
    Status.NO_SOIL_REGION: "image: no soil region",
    Status.NO_TIRE_DISK: "image: no tire disk",
    Status.TIRE_NOT_CIRCULAR: "image: the tire contour fails the circle's RMSE gate",
    Status.NO_CONTACT_AHEAD: "image: the soil does not touch the rim ahead of the wheel centre",
    Status.NO_LOADED_RIM: "image: no loaded soil on the rim",
    Status.NO_HIGH_STRESS: "image: no high-stress region near the wheel",
    Status.POINTS_OUT_OF_ORDER: "image: contact points out of order (θr < θm < θf fails)",
    Status.NEIGHBOUR_OVERFLOW: "SPH: neighbour list overflow",
    Status.NON_FINITE: "SPH: non-finite values (blow-up)",
    Status.LEFT_DOMAIN: "SPH: particles left the domain",
    Status.RUNAWAY_VELOCITY: "SPH: runaway velocity",
    Status.SKIN_EXCEEDED: "SPH: particles moved more than half the skin between rebuilds",
}
