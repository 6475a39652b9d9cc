"""Steady-state traction helpers: the slip for a required drawbar pull, the slip of maximum
drawbar pull and of best tractive efficiency. All are differentiable (implicitly, through
`jax.lax.custom_root`) and broadcast over their inputs."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_inputs
from ._errors import DiffterraError
from ._quadrature import DEFAULT_QUADRATURE, Quadrature
from ._sinkage import Solution, _solve
from ._sinkage import _tangent_solve as _diagonal_solve
from ._status import Status
from ._wheel_soil import _params, _pytree_dataclass

_GOLDEN = 0.6180339887498949
# the bracket shrinks to 0.618^44 ≈ 6e-10 of [0, 1]; the maximiser of a smooth objective is
# only defined to about √eps relative (the objective is flat there), so more steps buy nothing
_GOLDEN_STEPS = 44
_NOT_ACHIEVABLE_HIGH = int(Status.PULL_ABOVE_MAXIMUM)
_NOT_ACHIEVABLE_LOW = int(Status.PULL_BELOW_MINIMUM)


class SlipError(DiffterraError, ValueError):
    """A slip search has no answer for some inputs: the requested drawbar pull lies outside
    what the wheel delivers on [min_slip, s_peak] (`Status.PULL_ABOVE_MAXIMUM`,
    `Status.PULL_BELOW_MINIMUM`), or the sinkage solve at the slip found failed."""


@_pytree_dataclass
class SlipResult:
    """A slip found by a traction helper and the wheel state there.

    - `slip` [-]; `solution`: `Solution` at that slip (sinkage, forces, angles);
    - `converged`: bool; `status`: a `Status` code (CONVERGED; PULL_ABOVE_MAXIMUM: the
      requested pull above the maximum; PULL_BELOW_MINIMUM: below the pull at the lowest slip
      searched); `at_bound`: the optimum sits on the search interval's end
      (its derivative w.r.t. parameters is then zero: the bound is active).
    """

    slip: jax.Array
    solution: Solution
    converged: jax.Array
    status: jax.Array
    at_bound: jax.Array


def tractive_efficiency(solution: Solution, slip, radius):
    """η = Fx·v/(T·ω) = Fx·r·(1 − s)/T [-] for a driven wheel (v = rω(1 − s), eq. 2);
    0 where the torque is not positive."""
    ok = solution.torque > 0
    return jnp.where(ok, solution.drawbar_pull * radius * (1.0 - slip)
                     / jnp.where(ok, solution.torque, 1.0), 0.0)


def _objective(kind, wheel, soil, angles, load, slip, quadrature):
    sol = _solve(wheel, soil, angles, load, slip, quadrature, None, 60)
    if kind == "drawbar_pull":
        return sol.drawbar_pull
    return tractive_efficiency(sol, slip, wheel.radius)


def _golden_max(fn, lo, hi, steps=_GOLDEN_STEPS):
    """Maximiser of a unimodal fn on [lo, hi], elementwise, by golden-section search.

    fn is traced once: each trace inlines a whole sinkage solve and compile time grows with
    the copies, so each loop pass evaluates two stacked points — the first pass the two ends,
    every later one both interior points of the current bracket (none reused). That is twice
    the evaluations of the classic search (milliseconds) for one trace instead of two.
    """
    def points(a, b):
        return b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)

    def body(k, state):
        a, b, fc, fd, f_lo, f_hi = state
        # shrink on the values the last pass found at points(a, b) (none before pass 2)
        c, d = points(a, b)
        left = fc >= fd  # the maximum lies in [a, d]
        shrink = k >= 2
        a = jnp.where(shrink & ~left, c, a)
        b = jnp.where(shrink & left, d, b)
        c, d = points(a, b)
        ends = k == 0
        f_c, f_d = fn(jnp.stack([jnp.where(ends, lo, c), jnp.where(ends, hi, d)]))
        return (a, b, jnp.where(ends, fc, f_c), jnp.where(ends, fd, f_d),
                jnp.where(ends, f_c, f_lo), jnp.where(ends, f_d, f_hi))

    zero = jnp.zeros_like(lo)
    a, b, fc, fd, f_lo, f_hi = jax.lax.fori_loop(0, steps + 2, body,
                                                 (lo, hi, zero, zero, zero, zero))
    c, d = points(a, b)
    x = jnp.where(fc >= fd, c, d)
    # a monotone objective peaks on an end of the interval
    f_x = jnp.maximum(fc, fd)
    return jnp.where(f_hi > f_x, hi, jnp.where(f_lo > f_x, lo, x))


def _argmax_slip(kind, wheel, soil, angles, load, lo, hi, quadrature):
    def objective(s):
        return _objective(kind, wheel, soil, angles, load, s, quadrature)

    def slope(s):  # ∂objective/∂s: zero at an interior maximum
        return jax.jvp(objective, (s,), (jnp.ones_like(s),))[1]

    def search(_, s0):
        return _golden_max(objective, jnp.full_like(s0, lo), jnp.full_like(s0, hi))

    s0 = jnp.full(load.shape, 0.5 * (lo + hi), load.dtype)
    s_star = jax.lax.custom_root(slope, s0, search, _diagonal_solve)
    span = hi - lo
    at_bound = (s_star <= lo + 1e-9 * span) | (s_star >= hi - 1e-9 * span)
    # on an active bound the maximiser does not move with the parameters
    return jnp.where(at_bound, jax.lax.stop_gradient(s_star), s_star), at_bound


@functools.partial(jax.jit, static_argnames=("kind", "lo", "hi", "quadrature"))
def _optimum(kind, wheel, soil, angles, load, lo, hi, quadrature):
    wheel, soil, angles, (w,) = _params(wheel, soil, angles, load)
    s, at_bound = _argmax_slip(kind, wheel, soil, angles, w, lo, hi, quadrature)
    sol = _solve(wheel, soil, angles, w, s, quadrature, None, 60)
    return SlipResult(slip=s, solution=sol, converged=sol.converged,
                      status=jnp.zeros(s.shape, jnp.int32), at_bound=at_bound)


def max_drawbar_pull_slip(wheel, soil, angles, load, *, slip_range=(0.0, 1.0),
                          quadrature: Quadrature = DEFAULT_QUADRATURE) -> SlipResult:
    """The slip in `slip_range` at which the drawbar pull (eq. 10) is largest, at load W [N].

    Golden-section search (Fx(s) is unimodal for the Bekker–Wong model on [0, 1]); its
    derivative w.r.t. every parameter comes from ∂Fx/∂s = 0 by implicit differentiation.
    A maximum on the interval's end (e.g. sands whose pull still grows at s = 1) is flagged
    `at_bound` and has zero derivative.
    """
    check_inputs(wheel, soil, angles, slip=0.0, load=load)
    lo, hi = (float(x) for x in slip_range)
    return _optimum("drawbar_pull", wheel, soil, angles, load, lo, hi, quadrature)


def best_efficiency_slip(wheel, soil, angles, load, *, slip_range=(0.0, 1.0),
                         quadrature: Quadrature = DEFAULT_QUADRATURE) -> SlipResult:
    """The slip of best tractive efficiency η = Fx·v/(T·ω) (see `tractive_efficiency`)."""
    check_inputs(wheel, soil, angles, slip=0.0, load=load)
    lo, hi = (float(x) for x in slip_range)
    return _optimum("efficiency", wheel, soil, angles, load, lo, hi, quadrature)


def _bracketed_root(fn, a, b, tol, max_steps, fa=None, fb=None, *, return_ends=False):
    """Root of an increasing fn on [a, b], elementwise: regula falsi, with a bisection every
    third step so that the bracket always shrinks. Returns the better end when [a, b] holds
    no sign change. `fa`, `fb`: fn at the ends when the caller has them; otherwise the loop's
    first two steps evaluate them (one traced copy of fn, not two: a nested solve compiles
    once). With `return_ends`, returns (root, (fn(a), fn(b))) (for `custom_root(...,
    has_aux=True)`)."""
    given = fa is not None and fb is not None
    if not given:
        fa = fb = jnp.full_like(a, jnp.nan)
    first = 0 if given else 2                # the regula-falsi steps start here

    def cond(st):
        a, b, _, _, _, _, k = st
        return (k < first) | ((k < max_steps + first) & jnp.any((b - a) > tol))

    def body(st):
        a, b, fa, fb, fa0, fb0, k = st
        denom = fb - fa
        x = b - fb * (b - a) / jnp.where(denom != 0, denom, 1.0)
        x = jnp.where((denom != 0) & (x > a) & (x < b) & ((k - first) % 3 != 2), x,
                      0.5 * (a + b))
        if not given:                        # the ends first
            x = jnp.where(k == 0, a, jnp.where(k == 1, b, x))
        fx = fn(x)
        left = fx > 0  # the root lies in [a, x]
        active = ((b - a) > tol) & (k >= first)
        a2 = jnp.where(active & ~left, x, a)
        b2 = jnp.where(active & left, x, b)
        fa2 = jnp.where(active & ~left, fx, fa)
        fb2 = jnp.where(active & left, fx, fb)
        if not given:
            fa2, fa0 = (jnp.where(k == 0, fx, v) for v in (fa2, fa0))
            fb2, fb0 = (jnp.where(k == 1, fx, v) for v in (fb2, fb0))
        return a2, b2, fa2, fb2, fa0, fb0, k + 1

    a, b, fa, fb, fa0, fb0, _ = jax.lax.while_loop(cond, body,
                                                   (a, b, fa, fb, fa, fb, jnp.asarray(0)))
    root = jnp.where(jnp.abs(fa) < jnp.abs(fb), a, b)
    return (root, (fa0, fb0)) if return_ends else root


@functools.partial(jax.jit, static_argnames=("lo", "quadrature", "tol", "max_steps"))
def _slip_for_pull(wheel, soil, angles, load, pull, lo, quadrature, tol, max_steps):
    wheel, soil, angles, (w, f) = _params(wheel, soil, angles, load, pull)
    s_peak, _ = _argmax_slip("drawbar_pull", wheel, soil, angles, w, lo, 1.0, quadrature)
    s_peak = jax.lax.stop_gradient(s_peak)

    def pull_at(s):
        return _solve(wheel, soil, angles, w, s, quadrature, None, 60).drawbar_pull

    lo_arr = jnp.full_like(s_peak, lo)

    def search(res_fn, s0):   # the ends' residuals come back as aux (no derivative)
        return _bracketed_root(res_fn, lo_arr, s_peak, tol, max_steps, return_ends=True)

    s, ends = jax.lax.custom_root(lambda s: pull_at(s) - f, 0.5 * (lo + s_peak), search,
                                  _diagonal_solve, has_aux=True)
    r_lo, r_peak = jax.lax.stop_gradient(ends)          # Fx(lo) − f, Fx(s_peak) − f
    sol = _solve(wheel, soil, angles, w, s, quadrature, None, 60)
    status = jnp.where(r_peak < 0, _NOT_ACHIEVABLE_HIGH,
                       jnp.where(r_lo > 0, _NOT_ACHIEVABLE_LOW, 0)).astype(jnp.int32)
    converged = (status == 0) & sol.converged
    return SlipResult(slip=s, solution=sol, converged=converged, status=status,
                      at_bound=status != 0)


def slip_for_drawbar_pull(wheel, soil, angles, load, drawbar_pull, *, min_slip=-0.9,
                          quadrature: Quadrature = DEFAULT_QUADRATURE,
                          tol: float = 1e-12, max_steps: int = 100,
                          throw: bool = True) -> SlipResult:
    """The slip at which the wheel delivers `drawbar_pull` Fx [N] at load W [N] (eq. 10).

    Searches [min_slip, s_peak], where s_peak is the slip of maximum pull and Fx increases
    (skid, s < 0, gives negative pull: braking). Differentiable: ds/dp = −(∂Fx/∂p)/(∂Fx/∂s).
    A pull above the maximum (`Status.PULL_ABOVE_MAXIMUM`) or below the pull at `min_slip`
    (`Status.PULL_BELOW_MINIMUM`) gives `converged=False` and the slip at the nearest end.
    `throw` (as in `solve`): on concrete (non-traced) results, raise `SlipError` naming the
    first failed entry, its status and the pull the wheel delivers at that end; under `jit`
    nothing can raise: inspect `converged` / `status`.
    """
    check_inputs(wheel, soil, angles, slip=min_slip, load=load)
    res = _slip_for_pull(wheel, soil, angles, load, drawbar_pull, float(min_slip), quadrature,
                         float(tol), int(max_steps))
    if throw and not isinstance(res.converged, jax.core.Tracer):
        _raise_if_failed(res, drawbar_pull, load)
    return res


def _raise_if_failed(res: SlipResult, drawbar_pull, load):
    conv = np.asarray(res.converged)
    if conv.all():
        return
    idx = tuple(int(i) for i in np.argwhere(~conv)[0])
    pick = lambda x: float(np.broadcast_to(np.asarray(x), conv.shape)[idx])  # noqa: E731
    status = Status(int(pick(res.status)))
    if status == Status.CONVERGED:   # the slip search is fine, the sinkage solve is not
        status = Status(int(pick(res.solution.status)))
    where = f" at index {idx}" if conv.shape else ""
    more = f" ({int((~conv).sum())} of {conv.size} entries failed)" if conv.size > 1 else ""
    raise SlipError(
        f"slip_for_drawbar_pull{where}{more}: {status.message} (requested pull "
        f"{pick(drawbar_pull):.6g} N at load {pick(load):.6g} N; the wheel delivers "
        f"{pick(res.solution.drawbar_pull):.6g} N at slip {pick(res.slip):.4g}, the end of the "
        "searched range). Pass throw=False to get the result with its status.")
