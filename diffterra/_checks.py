"""Input validation for the public entry points.

Checks run only on concrete values: inside `jax.jit`/`vmap`/`grad` the leaves are tracers and
the checks are skipped (the traced path reports failure through status flags instead).
"""

from __future__ import annotations

import numpy as np
from jax.core import Tracer


def _concrete(x):
    if isinstance(x, Tracer):
        return None
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"expected a number or array of numbers, got {x!r}") from None


def _require(ok, message):
    if not np.all(ok):
        raise ValueError(message)


def _fmt(x):
    x = np.asarray(x)
    return f"{x.item():.6g}" if x.size == 1 else f"array with min {x.min():.6g}, max {x.max():.6g}"


def check_inputs(wheel, soil, angles, *, slip, load=None, sinkage=None):
    """Raise `ValueError` naming the offending field for out-of-domain inputs."""
    fields = {
        "Wheel.radius": wheel.radius, "Wheel.width": wheel.width,
        "Soil.kc": soil.kc, "Soil.kphi": soil.kphi, "Soil.n": soil.n, "Soil.c": soil.c,
        "Soil.phi": soil.phi, "Soil.K": soil.K,
        "ContactAngles.a0": angles.a0, "ContactAngles.a1": angles.a1,
        "ContactAngles.b0": angles.b0, "ContactAngles.b1": angles.b1,
        "slip": slip, "load": load, "sinkage": sinkage,
    }
    v = {}
    for name, x in fields.items():
        if x is None:
            continue
        c = _concrete(x)
        if c is None:
            continue
        _require(np.isfinite(c), f"{name} must be finite, got {_fmt(c)}")
        v[name] = c
    for name, unit in (("Wheel.radius", "m"), ("Wheel.width", "m"), ("Soil.K", "m"),
                       ("Soil.n", "")):
        if name in v:
            _require(v[name] > 0, f"{name} must be positive, got {_fmt(v[name])} {unit}".rstrip())
    if "load" in v:
        _require(v["load"] >= 0, f"load must be >= 0 N, got {_fmt(v['load'])}")
    if "sinkage" in v:
        _require(v["sinkage"] >= 0, f"sinkage must be >= 0 m, got {_fmt(v['sinkage'])}")
    if "slip" in v:
        s = v["slip"]
        _require((s > -1) & (s <= 1), f"slip must lie in (-1, 1] (eq. 2), got {_fmt(s)}")
    if all(k in v for k in ("Soil.kc", "Wheel.width", "Soil.kphi")):
        k = v["Soil.kc"] / v["Wheel.width"] + v["Soil.kphi"]
        _require(k > 0, "Soil.kc / Wheel.width + Soil.kphi must be positive (no bearing "
                 f"capacity otherwise): got {_fmt(k)} N/m^(n+2) for kc={_fmt(v['Soil.kc'])}, "
                 f"width={_fmt(v['Wheel.width'])} m, kphi={_fmt(v['Soil.kphi'])}")
    if "slip" in v and all(f"ContactAngles.{a}" in v for a in ("a0", "a1", "b0", "b1")):
        s = v["slip"]
        am = v["ContactAngles.a0"] + v["ContactAngles.a1"] * s
        br = v["ContactAngles.b0"] + v["ContactAngles.b1"] * s
        _require(am <= 1, "ContactAngles.a0 + a1*slip must be <= 1 (θm may not lie ahead of θf), "
                 f"got {_fmt(am)}")
        _require(br <= am, "ContactAngles.b0 + b1*slip must be <= a0 + a1*slip (θr may not lie "
                 f"ahead of θm), got {_fmt(br)} > {_fmt(am)}")
        _require(am >= -1, f"ContactAngles.a0 + a1*slip must be >= -1, got {_fmt(am)}")
