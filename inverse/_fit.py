"""Joint least-squares fit of contact-angle and pressure–sinkage parameters.

Residuals of every observed quantity (sinkage, drawbar pull, torque, θf, θm, θr per wheel row,
plate pressure per plate point) are scaled by a per-quantity uncertainty and stacked; the
model is `diffterra.solve` (eqs. 1–15), whose sinkage solve is differentiated implicitly, so the
Jacobian is exact (forward mode through `jax.lax.custom_root`, no finite differences). The
covariance is the Gauss–Newton one, s²(JᵀJ)⁻¹ in physical parameters, and identifiability is
read off the singular values of the column-scaled J.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import statistics
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import diffterra as dt
from diffterra import _compilation_cache

from . import _solvers
from ._data import OBS_COLUMNS, QUANTITIES, Observations, PlateCurves
from ._params import DEFAULT_FREE, Transform, as_pytrees, canonical, typical_scale
from ._params import UNITS as PARAM_UNITS

LOSSES = ("linear", "soft_l1", "huber", "cauchy")

#: Default residual scales (the uncertainty of one observation): a string "x%" is relative to
#: the observed magnitude (floored at 5 % of the largest magnitude of that quantity, so that a
#: drawbar pull near zero does not dominate), a number is absolute in SI units (rad for angles).
DEFAULT_SCALES = {"sinkage": "1%", "drawbar_pull": "1%", "torque": "1%",
                  "theta_f": math.radians(0.5), "theta_m": math.radians(0.5),
                  "theta_r": math.radians(0.5), "pressure": "1%"}
_RELATIVE_FLOOR = 0.05

#: the key of each quantity's scale in the column form (`scales_from_columns`): the data's
#: CSV column names, so a scale is stated in the unit of its column (angles in degrees)
SCALE_COLUMNS = {**OBS_COLUMNS, "pressure": "pressure_Pa"}


def scales_from_columns(spec: dict) -> dict:
    """Residual scales keyed as `DEFAULT_SCALES` from scales keyed by column name
    (`SCALE_COLUMNS`: sinkage_m, drawbar_pull_N, torque_Nm, theta_f_deg, theta_m_deg,
    theta_r_deg, pressure_Pa): a number in the column's unit (degrees for angles, converted
    to rad) or a percentage string such as "2%" (relative, as in `DEFAULT_SCALES`). Unknown
    keys and non-positive numbers raise ValueError; quantities not given are left out (the
    defaults stand)."""
    by_column = {c: q for q, c in SCALE_COLUMNS.items()}
    out = {}
    for key, value in spec.items():
        if key not in by_column:
            raise ValueError(f"unknown scale {key!r}; known: {', '.join(SCALE_COLUMNS.values())}")
        q = by_column[key]
        if isinstance(value, str):
            if not value.strip().endswith("%"):
                raise ValueError(f"scale {key}: a number in the column's unit or a percentage "
                                 f"such as '2%', got {value!r}")
            out[q] = value.strip()
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise ValueError(f"scale {key}: must be a positive number, got {value!r}")
        out[q] = math.radians(value) if key.endswith("_deg") else float(value)
    return out


class _Data(NamedTuple):
    """Traced arrays of one fit problem (wheel rows: shape (N,), stacked quantities (Q, N))."""

    load: jax.Array
    slip: jax.Array
    radius: jax.Array
    width: jax.Array
    observed: jax.Array  # (Q, N), 0 where missing
    mask: jax.Array  # (Q, N) 1.0 where observed
    inv_scale: jax.Array  # (Q, N) sqrt(weight) / scale
    plate_width: jax.Array
    plate_sinkage: jax.Array
    plate_pressure: jax.Array
    plate_inv_scale: jax.Array


@dataclasses.dataclass(frozen=True)
class _Config:
    transform: Transform
    quadrature: dt.Quadrature
    loss: str
    f_scale: float
    solver: str
    settings: _solvers.SolverSettings


# ---------------------------------------------------------------------------------------------
# Model and residuals (pure JAX)


def _predict(values, data: _Data, quadrature):
    soil, angles = as_pytrees(values)
    wheel = dt.Wheel(data.radius, data.width)
    sol = dt.solve(wheel, soil, angles, data.load, data.slip, quadrature=quadrature,
                   throw=False)
    wheel_pred = jnp.stack([getattr(sol, q) for q in QUANTITIES])
    # eq. (1) for the plates: p = (kc/b + kφ) z^n
    plate_pred = ((values["kc"] / data.plate_width + values["kphi"])
                  * jnp.exp(values["n"] * jnp.log(data.plate_sinkage)))
    return wheel_pred, plate_pred, sol.status


def _robust(r, loss, f_scale):
    """Residuals r̃ with ½Σr̃² = ½Σ f²ρ((r/f)²) (the robust cost of scipy's least_squares);
    r̃ = r·√(ρ(z)/z), written so that ρ(z)/z is finite at z = 0."""
    if loss == "linear":
        return r
    z = (r / f_scale) ** 2
    small = z < 1e-8
    zs = jnp.where(small, 1.0, z)
    if loss == "soft_l1":  # ρ = 2(√(1+z) − 1)
        ratio = 2.0 / (jnp.sqrt(1.0 + z) + 1.0)
    elif loss == "huber":  # ρ = z (z ≤ 1), 2√z − 1
        ratio = jnp.where(z <= 1.0, 1.0, (2.0 * jnp.sqrt(zs) - 1.0) / zs)
    elif loss == "cauchy":  # ρ = ln(1 + z)
        ratio = jnp.where(small, 1.0 - 0.5 * z, jnp.log1p(zs) / zs)
    else:
        raise ValueError(f"unknown loss {loss!r}; choose from {', '.join(LOSSES)}")
    return r * jnp.sqrt(ratio)


def _scaled_residuals(values, data: _Data, config: _Config):
    wheel_pred, plate_pred, _ = _predict(values, data, config.quadrature)
    return _residuals_from(wheel_pred, plate_pred, data, config)


def _residuals_from(wheel_pred, plate_pred, data: _Data, config: _Config):
    r_wheel = jnp.where(data.mask > 0, (wheel_pred - data.observed) * data.inv_scale, 0.0)
    r_plate = (plate_pred - data.plate_pressure) * data.plate_inv_scale
    r = jnp.concatenate([r_wheel.reshape(-1), r_plate])
    # a wild trial step must not poison the solver with NaN (jaxopt multiplies by 0/1 masks)
    r = jnp.where(jnp.isfinite(r), r, 1e10)
    return _robust(r, config.loss, config.f_scale)


def _free_vector(values, free):
    return jnp.stack([jnp.asarray(values[p]) for p in free])


def residual_fn(config: _Config):
    """r̃(u, data): the scaled (and robust) residual vector over the unconstrained parameters."""
    def residual_u(u, data):
        return _scaled_residuals(config.transform.to_physical(u), data, config)
    return residual_u


def _residuals_and_predictions(theta, data: _Data, config: _Config):
    """(r̃, (r̃, wheel predictions, plate predictions, status)) at the free physical values θ:
    one model evaluation gives both the residuals and what the analysis reports."""
    transform = config.transform
    values = dict(transform.fixed)
    values.update(zip(transform.free, (theta[i] for i in range(len(transform.free)))))
    wheel_pred, plate_pred, status = _predict(values, data, config.quadrature)
    r = _residuals_from(wheel_pred, plate_pred, data, config)
    return r, (r, wheel_pred, plate_pred, status)


@functools.lru_cache(maxsize=16)
def _compiled(config: _Config):
    """`run(u0, data)` → dict(u, theta, residuals, jacobian (∂r̃/∂θ), wheel_pred, plate_pred,
    status, iterations, converged).

    The model and its Jacobian are compiled once, as one function of θ (forward mode through
    the implicit sinkage solve). The default Levenberg–Marquardt, stepped on the host
    (`_solvers.levenberg_marquardt_host`), calls it once per trial point for r̃(u) and
    J_u = J_θ · ∂θ/∂u (∂θ/∂u of the parameter transform, a small function of its own).
    jaxopt's loop compiled with the model inside ("jaxopt-lm") took 2.6× longer to compile:
    each place it evaluates the residual or the Jacobian is a copy of the model in the
    program. The other solvers keep their compiled loop."""
    transform = config.transform
    jacobian = jax.jacfwd(functools.partial(_residuals_and_predictions, config=config),
                          has_aux=True)

    def flat_model(theta, *leaves):
        jac, (r, wheel_pred, plate_pred, status) = jacobian(theta, _Data(*leaves))
        return jac, r, wheel_pred, plate_pred, status

    programs = {}

    def model(theta, data):
        # traced once per data shape; a program switched the traced-program cache on
        # (`diffterra._compilation_cache`), so a second run of it skips tracing
        args = (theta, *data)
        shapes = tuple(jnp.shape(a) for a in args)
        if shapes not in programs:
            programs[shapes] = _compilation_cache.traced_program(
                flat_model, args, key=f"inverse.fit model and Jacobian {config!r}")
        jac, r, wheel_pred, plate_pred, status = programs[shapes](*args)
        return jac, (r, wheel_pred, plate_pred, status)

    def theta_of_u(u):
        theta = _free_vector(transform.to_physical(u), transform.free)
        return theta, theta

    chart = jax.jit(jax.jacfwd(theta_of_u, has_aux=True))

    def analysis(u, data):
        dtheta_du, theta = chart(u)
        jac, (r, wheel_pred, plate_pred, status) = model(theta, data)
        return dict(u=u, theta=theta, residuals=r, jacobian=jac, wheel_pred=wheel_pred,
                    plate_pred=plate_pred, status=status,
                    jac_u=np.asarray(jac) @ np.asarray(dtheta_du))   # host: no dispatch

    if config.solver == "lm":
        def run(u0, data):
            u, iterations, converged = _solvers.levenberg_marquardt_host(
                lambda u: analysis(u, data), u0, config.settings)
            return {**analysis(u, data), "iterations": iterations, "converged": converged}
        return run

    residual_u = residual_fn(config)
    solve = jax.jit(lambda u0, data: _solvers.run(config.solver, residual_u, u0, data,
                                                  config.settings))

    def run(u0, data):
        u, iterations, converged = solve(u0, data)
        return {**analysis(u, data), "iterations": iterations, "converged": converged}
    return run


# ---------------------------------------------------------------------------------------------
# Result


@dataclasses.dataclass(frozen=True)
class FitResult:
    """Outcome of `fit`. SI units (see `PARAMETERS` / `inverse.UNITS`).

    - `params`: every parameter by name (free ones fitted, the rest as fixed); a free parameter
      the data cannot determine is NaN (see `warnings` and `combinations`);
    - `stderr`: standard error of each free parameter (Gauss–Newton covariance); NaN where
      not identifiable; `covariance`, `correlation`: over `free`, in that order;
    - `combinations`: identifiable combinations of unidentifiable parameters, e.g.
      ``"kc/b + kphi at b = 0.285 m"`` → {"value", "stderr", "unit", "width_m"};
    - `residuals`: scaled residual per quantity and wheel row (NaN where not observed) and
      "pressure" per plate point; `predictions`: the fitted model's values (SI);
    - `cost`: ½Σr̃²; `dof`: observations − free parameters; `reduced_chi2`: 2·cost/dof;
    - `iterations`, `converged`; `condition_number` of the column-scaled Jacobian and its
      `singular_values`; `rank`; `status`: the sinkage-solve status per row at the fit;
    - `soil`, `angles`: the fitted model as pytrees, ready for `diffterra.solve` (for
      unidentifiable kc, kφ these hold one member of the family that fits equally well);
    - `warnings`: plain-language list.
    """

    params: dict
    stderr: dict
    free: tuple
    covariance: np.ndarray
    correlation: np.ndarray
    combinations: dict
    residuals: dict
    predictions: dict
    cost: float
    dof: int
    reduced_chi2: float
    iterations: int
    converged: bool
    condition_number: float
    singular_values: np.ndarray
    rank: int
    status: np.ndarray
    soil: dt.Soil
    angles: dt.ContactAngles
    warnings: list
    solver: str
    loss: str

    def interval(self, name, level=0.95):
        """Two-sided confidence interval of a free parameter from its standard error (normal
        approximation)."""
        z = statistics.NormalDist().inv_cdf(0.5 + 0.5 * level)
        return self.params[name] - z * self.stderr[name], self.params[name] + z * self.stderr[name]

    def to_json(self) -> dict:
        """The result as JSON-ready dict (NaN → None): params, stderr, correlation, cost,
        converged, warnings, and the diagnostics."""
        return {
            "params": {k: _num(v) for k, v in self.params.items()},
            "stderr": {k: _num(v) for k, v in self.stderr.items()},
            "correlation": {"names": list(self.free),
                            "matrix": [[_num(x) for x in row] for row in self.correlation]},
            "cost": _num(self.cost),
            "converged": bool(self.converged),
            "warnings": list(self.warnings),
            "free": list(self.free),
            "units": dict(PARAM_UNITS),
            "combinations": {k: {kk: _num(vv) if not isinstance(vv, str) else vv
                                 for kk, vv in v.items()} for k, v in self.combinations.items()},
            "iterations": int(self.iterations),
            "dof": int(self.dof),
            "reduced_chi2": _num(self.reduced_chi2),
            "condition_number": _num(self.condition_number),
            "rank": int(self.rank),
            "solver": self.solver,
            "loss": self.loss,
        }


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------------------------------
# fit


def _resolve_scale(spec, values, quantity):
    """Per-entry scale for `values` (NaN where missing) from a spec ("x%" or a number)."""
    if isinstance(spec, str):
        text = spec.strip()
        if not text.endswith("%"):
            raise ValueError(f"scale for {quantity} must be a number (SI) or a percentage "
                             f"such as '1%', got {spec!r}")
        frac = float(text[:-1]) / 100.0
        mag = np.abs(values)
        finite = np.isfinite(mag)
        top = mag[finite].max() if finite.any() else 1.0
        floor = _RELATIVE_FLOOR * top if top > 0 else 1.0
        scale = frac * np.maximum(np.where(finite, mag, floor), floor)
    else:
        scale = np.full(values.shape, float(spec))
    if not np.all(scale[np.isfinite(values)] > 0):
        raise ValueError(f"scale for {quantity} must be positive")
    return scale


def _build_data(obs: Observations, plates: PlateCurves | None, scales, weights, dtype):
    q_vals = np.stack([getattr(obs, q) for q in QUANTITIES])
    mask = np.isfinite(q_vals)
    inv = np.zeros_like(q_vals)
    for i, q in enumerate(QUANTITIES):
        s = _resolve_scale(scales[q], q_vals[i], q)
        w = np.broadcast_to(np.asarray(weights.get(q, 1.0), float), s.shape)
        inv[i] = np.where(mask[i], np.sqrt(w) / s, 0.0)
    if plates is None:
        pw = ps = pp = pinv = np.zeros(0)
    else:
        pw, ps, pp = plates.width, plates.sinkage, plates.pressure
        s = _resolve_scale(scales["pressure"], pp, "pressure")
        w = np.broadcast_to(np.asarray(weights.get("pressure", 1.0), float), s.shape)
        pinv = np.sqrt(w) / s
    arr = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    return _Data(arr(obs.load), arr(obs.slip), arr(obs.wheel_radius), arr(obs.wheel_width),
                 arr(np.where(mask, q_vals, 0.0)), arr(mask), arr(inv), arr(pw), arr(ps),
                 arr(pp), arr(pinv)), mask


def fit(observations: Observations, plates: PlateCurves | None = None, *,
        free=DEFAULT_FREE, soil: dt.Soil, angles: dt.ContactAngles = dt.ContactAngles(),
        init: dict | None = None, scales: dict | None = None, weights: dict | None = None,
        loss: str = "linear", f_scale: float = 3.0, solver: str = "lm",
        settings: _solvers.SolverSettings | None = None, absolute_scales: bool = False,
        quadrature: dt.Quadrature = dt.Quadrature(), rank_rtol: float | None = None
        ) -> FitResult:
    """Fit the free parameters of the Bekker–Wong model to wheel (and plate) observations.

    **Arguments:**

    - `observations`: `Observations` (any subset of sinkage, drawbar pull, torque, θf, θm, θr
      per row); `plates`: optional `PlateCurves` (eq. 1).
    - `free`: names from `PARAMETERS` (a0, a1, b0, b1, kc, kphi, n, c, phi, K) or a
      comma-separated string; default the paper's six.
    - `soil`, `angles`: values of the fixed parameters and the start of the free ones;
      `init`: a dict overriding some of them by name (SI; φ in rad).
    - `scales`: per-quantity uncertainty (keys as `DEFAULT_SCALES`: sinkage, drawbar_pull,
      torque, theta_f, theta_m, theta_r, pressure); "x%" relative, a number absolute in SI.
    - `weights`: per-quantity multipliers of the squared residuals (a number or per-row array).
    - `loss`: "linear" (least squares) or a robust "soft_l1", "huber", "cauchy" with
      `f_scale` in scale units (residuals beyond about f_scale·scale are down-weighted).
    - `solver`: "lm" (Levenberg–Marquardt around one compiled model + Jacobian, default),
      "jaxopt-lm" (jaxopt's, the same iteration compiled as one loop: slower to compile),
      "lbfgs" or "adam" (optax);
      `settings`: `SolverSettings`.
    - `absolute_scales`: if True the scales are taken as the true standard deviations
      (covariance (JᵀJ)⁻¹); otherwise (default) the covariance is rescaled by the residual
      variance s² = 2·cost/dof.
    - `quadrature`: the model's quadrature; `rank_rtol`: a singular value of the scaled
      Jacobian below rank_rtol·σmax marks a direction the data cannot see (default
      √eps·1e-1, about 1.5e-9 in float64).

    **Returns:** `FitResult`.
    """
    setup = _setup(observations, plates, free=free, soil=soil, angles=angles, init=init,
                   scales=scales, weights=weights, loss=loss, f_scale=f_scale, solver=solver,
                   settings=settings, quadrature=quadrature)
    config, data, u0, mask, values0, n_obs = setup
    run = _compiled(config)
    out = jax.device_get(run(u0, data))
    # A local search can end on a bound it was pushed onto early (e.g. a0 + a1 = 1 while kc, kφ
    # are still far off). Restart once with those parameters back at their start and keep the
    # better of the two.
    free = config.transform.free
    values = {**dict(config.transform.fixed), **dict(zip(free, map(float, out["theta"])))}
    edge = {p for _, _, params in _on_bounds(values, config.transform) for p in params}
    if edge:
        u1 = np.array(out["u"])
        for i, p in enumerate(free):
            if p in edge:
                u1[i] = float(u0[i])
        retry = jax.device_get(run(jnp.asarray(u1, u0.dtype), data))
        iterations = int(out["iterations"]) + int(retry["iterations"])
        cost0 = float(np.sum(out["residuals"] ** 2))
        cost1 = float(np.sum(retry["residuals"] ** 2))
        # the retry wins when it is lower beyond rounding; at the same cost, the converged one
        # (a bound approached through exp(u) → 0 never meets the tolerance, at no gain)
        same = abs(cost1 - cost0) <= 1e-8 * max(cost0, 1e-300)
        if (cost1 < cost0 and not same) or (same and bool(retry["converged"])
                                            and not bool(out["converged"])):
            out = retry
        out["iterations"] = iterations
    return _analyse(out, config, observations, plates, mask, values0, absolute_scales,
                    rank_rtol, n_obs)


def _setup(observations, plates, *, free, soil, angles, init, scales, weights, loss, f_scale,
           solver, settings, quadrature):
    """Validate a fit request; return (config, data, u0, mask, start values, observation count).
    """
    if loss not in LOSSES:
        raise ValueError(f"unknown loss {loss!r}; choose from {', '.join(LOSSES)}")
    if solver not in _solvers.SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose from {', '.join(_solvers.SOLVERS)}")
    free = canonical(free)
    values0 = {f.name: float(getattr(soil, f.name)) for f in dataclasses.fields(soil)}
    values0.update({f.name: float(getattr(angles, f.name)) for f in dataclasses.fields(angles)})
    for k, v in (init or {}).items():
        values0[canonical([k])[0]] = float(v)
    scales = {**DEFAULT_SCALES, **(scales or {})}
    unknown = set(scales) - set(DEFAULT_SCALES) | set(weights or {}) - set(DEFAULT_SCALES)
    if unknown:
        raise ValueError(f"unknown quantity in scales/weights: {sorted(unknown)}; known: "
                         f"{', '.join(DEFAULT_SCALES)}")
    n_obs = observations.count() + (0 if plates is None else len(plates))
    if n_obs < len(free):
        raise ValueError(f"{n_obs} observed values cannot determine {len(free)} free "
                         f"parameters ({', '.join(free)}): need at least as many observations "
                         "as free parameters")
    widths = np.concatenate([observations.widths()] + ([plates.widths()] if plates else []))
    transform = Transform.create(free, values0, widths, observations.slip)
    transform.check_start(values0)
    settings = settings or _solvers.SolverSettings()
    dtype = jnp.result_type(float)
    data, mask = _build_data(observations, plates, scales, weights or {}, dtype)
    config = _Config(transform, quadrature, loss, float(f_scale), solver, settings)
    u0 = jnp.asarray(transform.to_unconstrained(values0), dtype)
    return config, data, u0, mask, values0, n_obs


def _analyse(out, config, obs, plates, mask, values0, absolute_scales, rank_rtol, n_obs):
    transform, free = config.transform, config.transform.free
    theta = np.asarray(out["theta"], float)
    fitted = dict(transform.fixed)
    fitted.update(zip(free, theta))
    r = np.asarray(out["residuals"], float)
    jac = np.asarray(out["jacobian"], float)
    cost = 0.5 * float(r @ r)
    dof = n_obs - len(free)
    s2 = 1.0 if absolute_scales else (2.0 * cost / dof if dof > 0 else math.nan)

    widths = np.concatenate([obs.widths()] + ([plates.widths()] if plates else []))
    b_ref = float(np.exp(np.mean(np.log(widths))))
    d = np.array([typical_scale(p, fitted, b_ref) for p in free])
    js = jac * d
    u_svd, sv, vt = np.linalg.svd(js, full_matrices=False)
    eps = np.finfo(js.dtype).eps
    rtol = math.sqrt(eps) * 0.1 if rank_rtol is None else rank_rtol
    smax = sv[0] if sv.size else 0.0
    keep = sv > rtol * smax
    rank = int(keep.sum())
    cond = float(smax / sv[-1]) if sv[-1] > 0 else math.inf
    inv_s2 = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov_s = (vt.T * inv_s2) @ vt * s2
    cov = cov_s * np.outer(d, d)

    warnings = []
    unidentifiable = set()
    null_groups = []
    for i in np.flatnonzero(~keep):
        v = np.abs(vt[i])
        group = tuple(free[j] for j in np.flatnonzero(v > 0.2 * v.max()))
        null_groups.append(group)
        unidentifiable.update(group)
    stderr = {p: math.sqrt(max(cov[i, i], 0.0)) for i, p in enumerate(free)}
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    for i, p in enumerate(free):
        if p in unidentifiable:
            stderr[p] = math.nan
            corr[i, :] = corr[:, i] = math.nan
    params = dict(fitted)
    combinations = {}
    for group in null_groups:
        if set(group) == {"kc", "kphi"} and widths.size and np.allclose(widths, widths[0]):
            b = float(widths[0])
            g = np.array([1.0 / b if p == "kc" else 1.0 if p == "kphi" else 0.0 for p in free])
            value = fitted["kc"] / b + fitted["kphi"]
            se = math.sqrt(max(float(g @ cov @ g), 0.0))
            name = f"kc/b + kphi at b = {b:g} m"
            combinations[name] = {"value": value, "stderr": se, "unit": "N/m^(n+2)",
                                  "width_m": b}
            warnings.append(
                f"kc and kphi cannot be separated by this data: every observation uses one "
                f"width (b = {b:g} m), where they enter only as kc/b + kphi (eq. 1). Fitted "
                f"kc/b + kphi = {value:.6g} ± {se:.2g} N/m^(n+2); kc and kphi are reported as "
                "NaN. To separate them, add wheel tests with a second wheel width or plate "
                "pressure–sinkage curves at two plate widths (--plates).")
        else:
            warnings.append(
                f"the data does not determine {', '.join(group)} separately (rank-deficient "
                f"Jacobian: singular value ratio below {rtol:.1e}); they are reported as NaN. "
                "Add observations that vary with them, or fix some of them (fewer --free).")
    for p in unidentifiable:
        params[p] = math.nan

    # plain-language diagnostics
    if not bool(out["converged"]):
        warnings.append(
            f"the {config.solver} solver stopped after {int(out['iterations'])} iterations "
            "without meeting its tolerance: the result may not be the minimum (try a closer "
            "start, --solver lm, or more iterations).")
    _bound_warnings(fitted, transform, warnings)
    _domain_warnings(fitted, obs, warnings)
    for i in range(len(free)):
        for j in range(i + 1, len(free)):
            if abs(corr[i, j]) > 0.995:
                warnings.append(f"{free[i]} and {free[j]} are strongly correlated "
                                f"(ρ = {corr[i, j]:+.4f}): the data constrains mainly a "
                                "combination of the two.")
    status = np.asarray(out["status"])
    if np.any(status != 0):
        lines = ", ".join(str(int(x)) for x in obs.line[status != 0][:5])
        warnings.append(f"{int(np.sum(status != 0))} rows (lines {lines}) have no converged "
                        "sinkage at the fitted parameters (load beyond the soil's capacity).")
    if absolute_scales and dof > 0 and 2 * cost / dof > 4:
        warnings.append(f"residuals are {math.sqrt(2 * cost / dof):.1f}× the stated scales: "
                        "the scales understate the scatter or the model misfits.")

    wheel_pred = np.asarray(out["wheel_pred"], float)
    nq, nrow = len(QUANTITIES), len(obs)
    rw = r[: nq * nrow].reshape(nq, nrow)
    residuals = {q: np.where(mask[i], rw[i], np.nan) for i, q in enumerate(QUANTITIES)}
    predictions = {q: wheel_pred[i] for i, q in enumerate(QUANTITIES)}
    if plates is not None:
        residuals["pressure"] = r[nq * nrow:]
        predictions["pressure"] = np.asarray(out["plate_pred"], float)
    if config.loss != "linear":
        big = [(q, k) for q in residuals for k in np.flatnonzero(
            np.abs(np.nan_to_num(residuals[q])) > config.f_scale)]
        for q, k in big[:5]:
            line = obs.line[k] if q != "pressure" else plates.line[k]
            warnings.append(f"line {int(line)}: the {q} residual is treated as an outlier by "
                            f"the {config.loss} loss (beyond f_scale = {config.f_scale:g} "
                            "scale units).")
    soil, angles = as_pytrees(fitted)
    return FitResult(params=params, stderr=stderr, free=free, covariance=cov, correlation=corr,
                     combinations=combinations, residuals=residuals, predictions=predictions,
                     cost=cost, dof=dof, reduced_chi2=2 * cost / dof if dof > 0 else math.nan,
                     iterations=int(out["iterations"]), converged=bool(out["converged"]),
                     condition_number=cond, singular_values=sv, rank=rank, status=status,
                     soil=soil, angles=angles, warnings=warnings, solver=config.solver,
                     loss=config.loss)


def _on_bounds(v, transform: Transform, tol=1e-4):
    """(label, range, free parameters involved) for each Wong–Reece bound that the values `v`
    (all parameters by name) sit on; `transform` gives the free set and the smallest slip."""
    free = transform.free
    edges = []
    if "a0" in free and v["a0"] < tol:
        edges.append(("a0", "0 ≤ a0", ("a0",)))
    if "a1" in free and v["a1"] < tol:
        edges.append(("a1", "0 ≤ a1", ("a1",)))
    pair = tuple(p for p in ("a0", "a1") if p in free)
    if pair and v["a0"] + v["a1"] > 1 - tol:
        edges.append(("a0 + a1", "a0 + a1 ≤ 1", pair))
    if "b1" in free and (v["b1"] > -tol or v["b1"] < -1 + tol):
        edges.append(("b1", "−1 ≤ b1 ≤ 0", ("b1",)))
    if "b0" in free and v["b0"] < -1 + tol:
        edges.append(("b0", "−1 < b0", ("b0",)))
    # θr ≤ θm is approached through tanh, which flattens on the way (a converged search can
    # stop 2e-4 short of it): within 1e-3 (0.06° of θr − θm per rad of θf) counts as on it
    b0_max = float(transform.b0_max(v)) if "b0" in free else 1.0
    if "b0" in free and v["b0"] > b0_max - max(tol, 1e-3):
        s = transform.slip_min
        if s is None or b0_max >= 1.0:
            edges.append(("b0", "b0 < 1", ("b0",)))
        else:
            involved = tuple(p for p in ("a0", "a1", "b0", "b1") if p in free)
            edges.append(("b0", f"b0 + b1·s ≤ a0 + a1·s at the data's smallest slip s = {s:g}, "
                          "θr behind θm", involved))
    return edges


def _domain_warnings(v, obs, warnings):
    """Warn where the fitted angle coefficients put θr ahead of θm (b0 + b1·s > a0 + a1·s) at
    a wheel row: `diffterra.solve` refuses those rows. The fit keeps to θr ≤ θm when b0 is
    free (`Transform.b0_max`); with b0 fixed the fitted a0, a1 can still leave it."""
    s = np.asarray(obs.slip, float)
    ahead = (v["b0"] + v["b1"] * s) > (v["a0"] + v["a1"] * s) + 1e-12
    if np.any(ahead):
        lines = ", ".join(str(int(x)) for x in obs.line[ahead][:5])
        warnings.append(
            f"at {int(ahead.sum())} of {len(s)} rows (lines {lines}) the fitted coefficients put "
            "the exit angle θr ahead of the maximum-stress angle θm (b0 + b1·s > a0 + a1·s, "
            "eqs. 6–7): diffterra.solve refuses those rows. Free b0, or fix a0, a1 to values "
            "that keep θr behind θm.")


def _bound_warnings(v, transform, warnings, tol=1e-4):
    free = transform.free
    edges = _on_bounds(v, transform)
    # not a restart trigger (`fit`): n → 0 is approached through exp(u) and a restart from the
    # start only walks the same way for as many iterations again
    if "n" in free and v["n"] < tol:
        edges.append(("n", "n > 0, Bekker's exponent: the pressure no longer grows with "
                      "sinkage", ("n",)))
    for name, rng, _ in edges:
        warnings.append(f"{name} sits on the edge of its range ({rng}): the data "
                        "pulls it outside; its standard error assumes an interior minimum and "
                        "is not reliable.")
