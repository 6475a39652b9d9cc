"""Wheel kinematics: the slip ratio of eq. (2)."""

from __future__ import annotations

import jax.numpy as jnp


def slip_ratio(omega, v, radius):
    """Slip ratio s [-] from angular velocity ω [rad/s], forward speed v [m/s], radius r [m].

    Eq. (2): s = (rω − v)/(rω) when driving (rω ≥ v, s ∈ [0, 1]) and s = (rω − v)/v when
    skidding (rω < v, s ∈ [−1, 0)). A wheel at rest (rω = v = 0) has s = 0; both branches use
    double-`where` so the value and its gradient stay finite at v → 0 and ω → 0.
    """
    omega, v, radius = jnp.broadcast_arrays(*(jnp.asarray(x, jnp.result_type(x, 0.0))
                                              for x in (omega, v, radius)))
    rw = radius * omega
    drive = rw >= v
    denom = jnp.where(drive, rw, v)
    ok = denom != 0
    return jnp.where(ok, (rw - v) / jnp.where(ok, denom, 1.0), 0.0)
