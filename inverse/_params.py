"""The fitted parameters: names, units, bounds, and the bound-enforcing reparametrisation.

The solvers work on an unconstrained vector u; `to_physical(u)` maps it into the admissible set:

- n, c, K > 0 (exp); 0 < φ < π/2 (scaled logistic);
- Wong–Reece ranges (paper, after eq. 30): 0 ≤ a0, 0 ≤ a1, a0 + a1 ≤ 1 (softmax of (u0, u1, 0)
  when both are free, a logistic on [0, 1 − other] when one is), −1 ≤ b1 ≤ 0 (−logistic);
  b0 in (−1, b0_max) (a scaled tanh), b0_max = min(1, a0 + (a1 − b1)·s_min) with s_min the
  smallest slip of the wheel rows: the exit angle stays behind the maximum-stress angle,
  b0 + b1·s ≤ a0 + a1·s (θr ≤ θm, eqs. 6–7), at every row (a0 + (a1 − b1)·s grows with s,
  a1 ≥ 0 ≥ b1, so the smallest slip is the binding one); `diffterra.solve` refuses a row
  outside it. With b1 ≤ 0 the bound b0 < 1 keeps the paper's b0 + b1 ≤ 1. Where b0 is fixed
  and a0 or a1 free this is not enforced; `fit` warns when its result leaves it;
- kc/b + kφ > 0 for every width b in the data (wheels and plates). The modulus is linear in 1/b,
  so it is positive on the whole range once it is positive at the smallest and the largest width:
  with two or more widths u holds log k(b_min) and log k(b_max); with one width, log k(b) and
  kc itself (scaled), the direction the data cannot see.

Bounds are open: a start on a bound is moved inside by `_MARGIN`.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

import diffterra as dt

#: All parameters `fit` can free, in the canonical order of the parameter vector.
PARAMETERS = ("a0", "a1", "b0", "b1", "kc", "kphi", "n", "c", "phi", "K")
#: The default free set (the paper's six).
DEFAULT_FREE = ("a0", "a1", "b0", "kc", "kphi", "n")
UNITS = {"a0": "-", "a1": "-", "b0": "-", "b1": "-", "kc": "N/m^(n+1)", "kphi": "N/m^(n+2)",
         "n": "-", "c": "Pa", "phi": "rad", "K": "m"}
ALIASES = {"kφ": "kphi", "k_phi": "kphi", "k_c": "kc", "φ": "phi"}
_MARGIN = 1e-6


def canonical(names) -> tuple[str, ...]:
    """Validate free-parameter names (aliases allowed) and return them in canonical order."""
    if isinstance(names, str):
        names = [s for s in names.replace(" ", "").split(",") if s]
    out = []
    for name in names:
        key = ALIASES.get(name, name)
        if key not in PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}; choose from {', '.join(PARAMETERS)}")
        if key in out:
            raise ValueError(f"parameter {name!r} given twice")
        out.append(key)
    if not out:
        raise ValueError("no free parameters")
    return tuple(p for p in PARAMETERS if p in out)


def as_dict(soil: dt.Soil, angles: dt.ContactAngles) -> dict[str, float]:
    """Parameter values by name from the model's pytrees."""
    d = {f.name: float(getattr(soil, f.name)) for f in dataclasses.fields(soil)}
    d.update({f.name: float(getattr(angles, f.name)) for f in dataclasses.fields(angles)})
    return {p: d[p] for p in PARAMETERS}


def as_pytrees(values: dict) -> tuple[dt.Soil, dt.ContactAngles]:
    soil = dt.Soil(**{f.name: values[f.name] for f in dataclasses.fields(dt.Soil)})
    angles = dt.ContactAngles(**{f.name: values[f.name] for f in dataclasses.fields(
        dt.ContactAngles)})
    return soil, angles


def _logit(p):
    p = min(max(p, _MARGIN), 1.0 - _MARGIN)
    return math.log(p / (1.0 - p))


def _sigmoid(u):
    return 1.0 / (1.0 + jnp.exp(-u))


def _exp(u):
    # clipped so that a wild trial step of the solver stays finite (no NaN in the residuals)
    return jnp.exp(jnp.clip(u, -200.0, 200.0))


def _log(x):
    return math.log(max(x, _MARGIN * abs(x) + 1e-300))


@dataclasses.dataclass(frozen=True)
class Transform:
    """u ↔ physical values for a free set, given the fixed values and the data's widths.

    Static (hashable) configuration: `free`, the fixed values, the width range [m], the kc
    scale used when kc's direction is unobserved and `slip_min`, the smallest slip of the
    wheel rows (None without wheel rows: no bound on b0 but b0 < 1).
    """

    free: tuple[str, ...]
    fixed: tuple[tuple[str, float], ...]
    b_min: float
    b_max: float
    kc_scale: float
    slip_min: float | None = None

    @classmethod
    def create(cls, free, values: dict, widths, slips=()) -> Transform:
        widths = np.asarray(widths, float)
        b_min, b_max = float(widths.min()), float(widths.max())
        kc_scale = max(abs(values["kc"]), math.sqrt(b_min * b_max) * abs(values["kphi"]), 1.0)
        fixed = tuple((p, float(values[p])) for p in PARAMETERS if p not in free)
        slips = np.asarray(slips, float)
        slip_min = float(slips.min()) if slips.size else None
        return cls(tuple(free), fixed, b_min, b_max, kc_scale, slip_min)

    def b0_max(self, values: dict):
        """The largest b0 that keeps θr ≤ θm at every wheel row: min(1, a0 + (a1 − b1)·s_min)
        (kept above −1 by `_MARGIN`), from the values of a0, a1, b1 (floats or jax scalars)."""
        if self.slip_min is None:
            return 1.0
        hi = values["a0"] + (values["a1"] - values["b1"]) * self.slip_min
        return jnp.clip(hi, -1.0 + _MARGIN, 1.0)

    @property
    def two_widths(self):
        return self.b_max > self.b_min * (1 + 1e-12)

    def to_physical(self, u) -> dict:
        """Physical values (jax scalars) of all parameters from the unconstrained vector u."""
        free = self.free
        get = dict(zip(free, (u[i] for i in range(len(free)))))
        v = dict(self.fixed)
        out = {}
        # contact-angle coefficients
        if "a0" in free and "a1" in free:
            e0, e1 = _exp(get["a0"]), _exp(get["a1"])
            den = 1.0 + e0 + e1
            out["a0"], out["a1"] = e0 / den, e1 / den
        elif "a0" in free:
            out["a0"] = (1.0 - v["a1"]) * _sigmoid(get["a0"])
        elif "a1" in free:
            out["a1"] = (1.0 - v["a0"]) * _sigmoid(get["a1"])
        if "b1" in free:
            out["b1"] = -_sigmoid(get["b1"])
        if "b0" in free:  # in (−1, b0_max): tanh(u) itself when b0_max = 1
            hi = self.b0_max({**v, **out})
            out["b0"] = -1.0 + 0.5 * (hi + 1.0) * (1.0 + jnp.tanh(get["b0"]))
        # pressure–sinkage moduli
        lo, hi = 1.0 / self.b_max, 1.0 / self.b_min  # 1/b range
        if "kc" in free and "kphi" in free:
            if self.two_widths:
                k_small_b, k_large_b = _exp(get["kc"]), _exp(get["kphi"])
                kc = (k_small_b - k_large_b) / (hi - lo)
                out["kc"], out["kphi"] = kc, k_large_b - kc * lo
            else:
                kc = self.kc_scale * get["kc"]
                out["kc"], out["kphi"] = kc, _exp(get["kphi"]) - kc * lo
        elif "kc" in free:
            out["kc"] = max(-v["kphi"] * self.b_min, -v["kphi"] * self.b_max) + _exp(get["kc"])
        elif "kphi" in free:
            out["kphi"] = max(-v["kc"] * lo, -v["kc"] * hi) + _exp(get["kphi"])
        for p in ("n", "c", "K"):
            if p in free:
                out[p] = _exp(get[p])
        if "phi" in free:
            out["phi"] = 0.5 * math.pi * _sigmoid(get["phi"])
        v.update(out)
        return v

    def to_unconstrained(self, values: dict) -> np.ndarray:
        """u for physical `values` (moved strictly inside the bounds); inverse of
        `to_physical`."""
        free, v = self.free, dict(values)
        u = {}
        if "a0" in free and "a1" in free:
            a0 = min(max(v["a0"], _MARGIN), 1 - 2 * _MARGIN)
            a1 = min(max(v["a1"], _MARGIN), 1 - _MARGIN - a0)
            rest = max(1.0 - a0 - a1, _MARGIN)
            u["a0"], u["a1"] = math.log(a0 / rest), math.log(a1 / rest)
        elif "a0" in free:
            u["a0"] = _logit(v["a0"] / max(1.0 - v["a1"], _MARGIN))
        elif "a1" in free:
            u["a1"] = _logit(v["a1"] / max(1.0 - v["a0"], _MARGIN))
        if "b1" in free:
            u["b1"] = _logit(-v["b1"])
        if "b0" in free:
            hi = float(self.b0_max(v))
            t = 2.0 * (v["b0"] + 1.0) / (hi + 1.0) - 1.0
            # a start beyond b0_max (θr ahead of θm) goes 90 % of the way from −1 to b0_max,
            # not onto the bound, where tanh is flat and the search would stick
            t = 0.8 if t >= 1.0 else max(t, -1 + _MARGIN)
            u["b0"] = math.atanh(min(t, 1 - _MARGIN))
        lo, hi = 1.0 / self.b_max, 1.0 / self.b_min
        k_of = lambda inv_b: v["kc"] * inv_b + v["kphi"]  # noqa: E731
        if "kc" in free and "kphi" in free:
            if self.two_widths:
                u["kc"], u["kphi"] = _log(k_of(hi)), _log(k_of(lo))
            else:
                u["kc"], u["kphi"] = v["kc"] / self.kc_scale, _log(k_of(lo))
        elif "kc" in free:
            u["kc"] = _log(v["kc"] - max(-v["kphi"] * self.b_min, -v["kphi"] * self.b_max))
        elif "kphi" in free:
            u["kphi"] = _log(v["kphi"] - max(-v["kc"] * lo, -v["kc"] * hi))
        for p in ("n", "c", "K"):
            if p in free:
                u[p] = _log(v[p])
        if "phi" in free:
            u["phi"] = _logit(v["phi"] / (0.5 * math.pi))
        return np.array([u[p] for p in free], float)

    def check_start(self, values: dict):
        """Raise `ValueError` if the start violates a bound that cannot be moved inside."""
        for p in ("n", "K"):
            if values[p] <= 0:
                raise ValueError(f"{p} must be positive, got {values[p]}")
        for b in (self.b_min, self.b_max):
            if values["kc"] / b + values["kphi"] <= 0 and not (
                    "kc" in self.free or "kphi" in self.free):
                raise ValueError(f"kc/b + kphi <= 0 at width b = {b} m with kc, kphi fixed")
        if "a0" in self.free and "a1" not in self.free and not 0 <= values["a1"] < 1:
            raise ValueError(f"fixed a1 = {values['a1']} leaves no room for a0 in [0, 1 - a1]")
        if "a1" in self.free and "a0" not in self.free and not 0 <= values["a0"] < 1:
            raise ValueError(f"fixed a0 = {values['a0']} leaves no room for a1 in [0, 1 - a0]")


def typical_scale(name: str, values: dict, b_ref: float) -> float:
    """A scale per parameter for the scaled Jacobian (condition number, rank test): the
    magnitude for dimensional parameters, 1 for the dimensionless angle coefficients and the
    sinkage exponent n (its range is 0–1.3; scaled by its own magnitude, an n fitted towards
    its bound 0 would look unidentifiable although the data pins it there). kc and kφ are
    measured against each other at the reference width (kc/b_ref ~ kφ)."""
    if name in ("a0", "a1", "b0", "b1", "n"):
        return 1.0
    if name == "kc":
        return max(abs(values["kc"]), b_ref * abs(values["kphi"]))
    if name == "kphi":
        return max(abs(values["kphi"]), abs(values["kc"]) / b_ref)
    return max(abs(values[name]), 1e-12)
