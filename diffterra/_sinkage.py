"""Sinkage from the vertical load balance Fz(z) = W (eqs. 12–15), implicitly differentiated."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_inputs
from ._errors import DiffterraError
from ._quadrature import DEFAULT_QUADRATURE, Quadrature
from ._status import Status
from ._wheel_soil import (
    _MATERIALISE_FROM,
    ContactAngles,
    Forces,
    Soil,
    Wheel,
    _angles,
    _arc_inputs,
    _arc_sensitivities,
    _ArcInputs,
    _forces,
    _forces_of,
    _params,
    _pytree_dataclass,
    _safe_pow,
    _vertical_force,
)

# Status codes of `Solution.status` (`Status`; failure as data, `solve(throw=True)` raises).
CONVERGED = int(Status.CONVERGED)
OVER_CAPACITY = int(Status.OVER_CAPACITY)    # no root below the wheel radius: W > Fz(z = r)
MAX_ITERATIONS = int(Status.MAX_ITERATIONS)
STALLED = int(Status.STALLED)   # rtol below the quadrature's rounding: the closest point reached


class SinkageError(DiffterraError, ValueError):
    """The load balance Fz(z) = W has no solution (or did not converge) for some inputs."""


@_pytree_dataclass
class Solution(Forces):
    """`Forces` at the sinkage that balances the load, plus solver diagnostics.

    - `residual`: Fz − W [N]; `iterations`: solver steps taken (power-law, secant,
      interpolation or bisection);
    - `converged`: bool; `status`: a `Status` code per entry (CONVERGED, OVER_CAPACITY,
      MAX_ITERATIONS or STALLED: rtol below the quadrature's rounding).
    """

    residual: jax.Array
    iterations: jax.Array
    converged: jax.Array
    status: jax.Array


def _default_rtol(dtype):
    # 1e-10·W in float64 (the contract); in float32 the quadrature sums carry ~1e-7 round-off,
    # so the floor is 2^7 machine epsilons (1.5e-5).
    return max(1e-10, 2.0**7 * float(jnp.finfo(dtype).eps))


def _static_sinkage(wheel, soil, load):
    k = soil.kc / wheel.width + soil.kphi
    base = 3.0 * load / ((3.0 - soil.n) * wheel.width * k * jnp.sqrt(2.0 * wheel.radius))
    return _safe_pow(base, 2.0 / (2.0 * soil.n + 1.0))


def static_sinkage(wheel: Wheel, soil: Soil, load) -> jax.Array:
    """Static sinkage z0 [m] of a rigid wheel, Bekker's closed form (eq. 13):

    z0 = (3 W / ((3 − n) b (kc/b + kφ) √(2r)))^(2/(2n + 1)).

    It integrates k z(x)^n under a parabolic rim z(x) = z0 − x²/(2r) with (1 − u²)^n ≈ 1 − n u²,
    so it is exact for n = 1 and small z/r, and otherwise a few percent off the full solve.
    """
    check_inputs(wheel, soil, _NO_ANGLES, slip=0.0, load=load)
    wheel, soil, _, (w,) = _params(wheel, soil, _NO_ANGLES, load)
    return _static_sinkage(wheel, soil, w)


_NO_ANGLES = ContactAngles(0.0, 0.0, 0.0, 0.0)


#: a step whose entries left to evaluate are at most this many evaluates only those (gathered),
#: in batches of more than twice as many; 0 (the default): every step evaluates every entry.
#: An entry that needs one step more than the rest of its chunk (0.2 % of
#: `benchmarks/bench_bekker_wong.py`'s sample, at high load and slip, where 79 of 97 chunks of
#: its 1e5 batch take that step: benchmarks/results/solve_iterations.md) costs the whole chunk
#: a pass. Off until its throughput and its compile time (a second copy of the evaluation in
#: the loop; an ad hoc look saw it compile slower) are measured against 0 on a quiet machine
STRAGGLERS = 0


def _bracketed_secant(evaluate, z0, z_max, load, p, rtol, max_steps, evaluate_at=None):
    """Safeguarded root of residual(z) = Fz(z) − W on [0, z_max], elementwise over a batch.

    `evaluate(z)` returns (residual, aux): aux (a pytree of arrays shaped like z, here Fx and T
    from the same quadrature pass) is carried along and returned at the final z.
    `evaluate_at(z, index)`, where given, does the same for the entries `index` (flat
    indices) alone: a step with at most `STRAGGLERS` entries still to evaluate evaluates only
    those (the others keep their values; the same arithmetic per entry).

    Fz grows roughly like z^(n+1/2), so h(z) = Fz^p − W^p with p = 1/(n + 1/2) is nearly linear
    in z. The first step is the power-law Newton step z·(W/Fz)^p (exact for Fz ∝ z^(n+1/2)),
    the second a secant step on h, later ones inverse quadratic interpolation through the last
    three points (order 1.84 against the secant's 1.62; on the paper's clay every entry of
    `benchmarks/bench_bekker_wong.py`'s sample meets 1e-10·W after three steps, where secant
    steps left 11 % needing a fourth). None needs a derivative: each step costs one fused
    evaluation of Fz. A step that leaves the bracket [lo, hi] bisects; a step past z_max first
    evaluates Fz(z_max), and an entry whose load exceeds Fz(z_max) ends with lo = z_max (no
    root: over capacity). A step below z's rounding stops the entry (stalled: the tolerance
    is finer than the quadrature resolves).

    Returns (z, residual at z, lo, iterations, aux at z, stalled).
    """
    dtype = z0.dtype
    tol = rtol * load
    load_p = _safe_pow(load, p)
    tiny = jnp.finfo(dtype).tiny

    def transformed(f):
        fz = f + load
        ok = fz > 0
        return jnp.where(ok, _safe_pow(fz, p), 0.0) - load_p, ok

    def cond(state):
        return jnp.any(~state["done"]) & (state["k"] < max_steps)

    def body(st):
        z, f, h, ok = st["z"], st["f"], st["h"], st["ok"]
        lo, hi, hi_known = st["lo"], st["hi"], st["hi_known"]
        first = st["k"] == 0
        # power-law step (first) or secant step on h
        power_step = z * _safe_pow(load / jnp.where(ok, f + load, 1.0), p)
        dz = z - st["z_prev"]
        dh = h - st["h_prev"]
        secant_ok = ok & st["ok_prev"] & (jnp.abs(dh) > tiny) & (dz != 0)
        secant = z - h * dz / jnp.where(secant_ok, dh, 1.0)
        # inverse quadratic interpolation through the last three points (z as a quadratic
        # in h), where they are distinct: order 1.84 against the secant's 1.62
        ha, hb, za, zb = st["h_prev2"], st["h_prev"], st["z_prev2"], st["z_prev"]
        dab, dac, dbc = ha - hb, ha - h, hb - h
        quad_ok = (secant_ok & st["ok_prev2"] & (st["k"] >= 2) & (jnp.abs(dab) > tiny)
                   & (jnp.abs(dac) > tiny))
        one = jnp.where(quad_ok, 1.0, 0.0) + jnp.where(quad_ok, 0.0, 1.0)
        iqi = (za * hb * h / jnp.where(quad_ok, dab * dac, one)
               - zb * ha * h / jnp.where(quad_ok, dab * dbc, one)
               + z * ha * hb / jnp.where(quad_ok, dac * dbc, one))
        secant = jnp.where(quad_ok & jnp.isfinite(iqi), iqi, secant)
        z_try = jnp.where(first, power_step, secant)
        valid = ok & jnp.where(first, True, secant_ok) & jnp.isfinite(z_try)
        inside = valid & (z_try > lo) & (z_try < hi)
        beyond = valid & (z_try >= hi) & ~hi_known
        z_new = jnp.where(inside, z_try, jnp.where(beyond, hi, 0.5 * (lo + hi)))
        # a step below z's rounding, or the last two points alike to rounding (h is monotone
        # in z): the tolerance is below what the quadrature's rounding resolves; stop on the
        # point reached (the status says it did not converge) rather than bisect a bracket
        # whose far end may still be the start
        stalled = ~first & ok & st["ok_prev"] & (
            (dz == 0) | (jnp.abs(dh) <= tiny)
            | (valid & (jnp.abs(z_try - z) <= 8 * jnp.finfo(dtype).eps * jnp.abs(z))))
        z_new = jnp.where(st["done"] | stalled, z, z_new)
        if evaluate_at is None:
            f_new, aux_new = evaluate(z_new)
        else:
            need = (~st["done"] & ~stalled).reshape(-1)

            def few(_):
                # the entries to evaluate, padded with copies of the first of them
                index = jnp.nonzero(need, size=STRAGGLERS, fill_value=jnp.argmax(need))[0]
                f_at, aux_at = evaluate_at(z_new.reshape(-1)[index], index)

                def put(full, part):
                    return full.reshape(-1).at[index].set(part).reshape(full.shape)

                return put(st["f"], f_at), jax.tree.map(put, st["aux"], aux_at)

            f_new, aux_new = jax.lax.cond(jnp.sum(need) <= STRAGGLERS, few,
                                          lambda _: evaluate(z_new), None)
        h_new, ok_new = transformed(f_new)
        below = f_new < 0
        lo_new = jnp.where(below, z_new, lo)
        hi_new = jnp.where(below, hi, z_new)
        hi_known_new = hi_known | (z_new >= hi)
        collapsed = (hi_new - lo_new) <= 4 * jnp.finfo(dtype).eps * hi_new
        converged = (jnp.abs(f_new) <= tol) | collapsed
        done = st["done"] | stalled | converged
        active = ~st["done"]
        return dict(z=z_new, f=f_new, h=h_new, ok=ok_new,
                    z_prev=jnp.where(active, z, st["z_prev"]),
                    h_prev=jnp.where(active, h, st["h_prev"]),
                    ok_prev=jnp.where(active, ok, st["ok_prev"]),
                    z_prev2=jnp.where(active, st["z_prev"], st["z_prev2"]),
                    h_prev2=jnp.where(active, st["h_prev"], st["h_prev2"]),
                    ok_prev2=jnp.where(active, st["ok_prev"], st["ok_prev2"]),
                    lo=lo_new, hi=hi_new, hi_known=hi_known_new, done=done,
                    stalled=st["stalled"] | (active & stalled & ~converged),
                    it=st["it"] + active.astype(jnp.int32), k=st["k"] + 1, aux=aux_new)

    f0, aux0 = evaluate(z0)
    h0, ok0 = transformed(f0)
    below = f0 < 0
    state = dict(z=z0, f=f0, h=h0, ok=ok0, z_prev=z0, h_prev=h0, ok_prev=ok0,
                 z_prev2=z0, h_prev2=h0, ok_prev2=ok0,
                 lo=jnp.where(below, z0, 0.0), hi=jnp.where(below, z_max, z0),
                 hi_known=~below, done=(jnp.abs(f0) <= tol) | (load <= 0),
                 stalled=jnp.zeros(z0.shape, bool),
                 it=jnp.zeros(z0.shape, jnp.int32), k=jnp.asarray(0), aux=aux0)
    st = jax.lax.while_loop(cond, body, state)
    return st["z"], st["f"], st["lo"], st["it"], st["aux"], st["stalled"]


def _tangent_solve(g, y):
    # Fz(z) is elementwise in z, so its linearisation is diagonal: divide by g(1).
    d = g(jnp.ones_like(y))
    nonzero = d != 0
    return jnp.where(nonzero, y / jnp.where(nonzero, d, 1.0), 0.0)


# Batches are solved in chunks of this many entries (lax.map over chunks): each chunk's loop stops
# when that chunk has converged and its working set stays in cache (faster than one while loop
# over a 1e5 batch on a 2-core CPU in development measurements; 1024 was the best of 64–4096).
CHUNK = 1024


#: node values (wheels × nodes) per group of the implicit derivative's sensitivity passes
#: (`_implicit_solve_jvp`): 256 wheels at the default rule, 682 at the fast one; batches
#: below two groups stay whole. At the default rule in a batch of 1000 grouping made the
#: Jacobian about 2× faster (ad hoc, beside an SPH run: bekker_wong.md has the clean figures)
_TANGENT_NODES = 32768


def _solve(wheel, soil, angles, load, slip, quadrature, rtol, max_steps, implicit=True,
           sinkage_guess=None):
    extra = () if sinkage_guess is None else (sinkage_guess,)
    wheel, soil, angles, (w, s, *guess) = _params(wheel, soil, angles, load, slip, *extra)
    guess = guess[0] if guess else None
    if w.size <= CHUNK:
        return _solve_broadcast(wheel, soil, angles, w, s, quadrature, rtol, max_steps, implicit,
                                guess)
    return _map_in_groups(
        lambda a: _solve_broadcast(*a[:5], quadrature, rtol, max_steps, implicit, a[5]),
        (wheel, soil, angles, w, s, guess), CHUNK, w.shape)


def _map_in_groups(fn, args, group: int, shape):
    """`fn` over the arrays of `args` (all of `shape`) in groups of `group` entries, one group
    at a time (`lax.map`; the last group padded with copies of the last entry), the results
    (arrays of the group's shape) put back into `shape`."""
    size = int(np.prod(shape))
    pad = -size % group

    def to_groups(x):
        return jnp.pad(x.reshape(-1), (0, pad), mode="edge").reshape(-1, group)

    out = jax.lax.map(fn, jax.tree.map(to_groups, args))
    return jax.tree.map(lambda x: x.reshape(-1)[:size].reshape(shape), out)


def _solve_broadcast(wheel, soil, angles, w, s, quadrature, rtol, max_steps, implicit,
                     guess=None):
    rtol = _default_rtol(w.dtype) if rtol is None else rtol
    guess = jnp.full_like(w, jnp.nan) if guess is None else guess
    if implicit:
        return _implicit_solve(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps)
    # differentiate through the iterations (forward mode); tests compare with implicit
    return _iterate(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps)


def _iterate(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps):
    """The sinkage iterations; in large batches every step's one quadrature pass gives Fz, Fx
    and T together, so the forces at the root come with it (no pass after the solve)."""
    nondiff = jax.lax.stop_gradient
    r = nondiff(wheel.radius)
    # start from the caller's guess (warm start) where it is usable, else from eq. 13; kept
    # strictly inside (0, r); a zero load sits at z = 0
    z_start = nondiff(_static_sinkage(wheel, soil, w))
    guess = nondiff(guess)
    z_start = jnp.where(jnp.isfinite(guess) & (guess > 0), guess, z_start)
    z_init = jnp.where(w > 0, jnp.clip(z_start, jnp.finfo(w.dtype).eps * r, 0.999 * r), 0.0)
    p = nondiff(1.0 / (soil.n + 0.5))

    # Large batches: every pass computes Fx, Fz and T (the node values computed once,
    # `_wheel_soil._materialise`); small ones: Fz alone, then one pass for Fx and T (there the
    # loop that keeps the node values costs more than it saves)
    fused = w.size * 4 * quadrature.order >= _MATERIALISE_FROM

    def evaluate(z):
        if not fused:
            return _vertical_force(wheel, soil, angles, z, s, quadrature) - w, ()
        f = _forces(wheel, soil, angles, z, s, quadrature)
        return f.vertical_force - w, (f.drawbar_pull, f.torque)

    def evaluate_at(z, index):   # the entries `index` alone (flat indices)
        wh, so, an, ss, ww = jax.tree.map(lambda x: x.reshape(-1)[index],
                                          (wheel, soil, angles, s, w))
        f = _forces(wh, so, an, z, ss, quadrature)
        return f.vertical_force - ww, (f.drawbar_pull, f.torque)

    z, res, lo, it, forces, stalled = _bracketed_secant(
        evaluate, z_init, r, nondiff(w), p, rtol, max_steps,
        evaluate_at if fused and STRAGGLERS > 0 and w.size > 2 * STRAGGLERS else None)
    if fused:
        fx, torque = forces
    else:
        out = _forces(wheel, soil, angles, z, s, quadrature, vertical_force=w)
        fx, torque = out.drawbar_pull, out.torque
    over = lo >= r
    conv = ~over & (jnp.abs(res) <= rtol * w)
    status = jnp.where(over, OVER_CAPACITY, jnp.where(
        conv, CONVERGED, jnp.where(stalled, STALLED, MAX_ITERATIONS)))
    theta_f, theta_m, theta_r = _angles(wheel, angles, z, s)
    # Fz = W + residual: at the root its derivative is that of W (implicit function theorem)
    return Solution(sinkage=z, drawbar_pull=fx, vertical_force=w + nondiff(res),
                    torque=torque, theta_f=theta_f, theta_m=theta_m, theta_r=theta_r, residual=res,
                    iterations=it, converged=conv, status=status.astype(jnp.int32))


@functools.partial(jax.custom_jvp, nondiff_argnums=(6, 7, 8))
def _implicit_solve(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps):
    """`_iterate`, differentiated by the implicit function theorem instead of through the
    iterations: with F(p, z) = (Fx, Fz, T) at parameters p and Fz(p, z) = W,

        dz = (dW − ∂Fz/∂p·dp) / (∂Fz/∂z),   dF = ∂F/∂p·dp + ∂F/∂z·dz,

    at the root. This is what `jax.lax.custom_root` does for z alone; written as a JVP rule
    it also differentiates the forces that the solve's last pass computed, so no pass follows
    the solve. ∂F/∂p·dp and ∂F/∂z come from the arc integrals' partials w.r.t. their nine
    per-wheel inputs (`_wheel_soil._arc_sensitivities`: one pass with the stress-law partials
    and three forward-mode passes for the geometry), computed once whatever the number of
    tangent directions: a Jacobian w.r.t. p parameters adds per-wheel arithmetic only."""
    return _iterate(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps)


@_implicit_solve.defjvp
def _implicit_solve_jvp(quadrature, rtol, max_steps, primals, tangents):
    wheel, soil, angles, w, s, guess = primals
    d_wheel, d_soil, d_angles, d_w, d_s, _ = tangents
    sol = _iterate(wheel, soil, angles, w, s, guess, quadrature, rtol, max_steps)
    z = sol.sinkage

    def inputs(wheel, soil, angles, s, z):
        return _arc_inputs(wheel, soil, angles, z, s)

    def assemble(wheel, angles, s, z, integrals):   # `_forces` from the arc integrals
        return _forces_of(wheel, z, integrals, _angles(wheel, angles, z, s))

    # The arc integrals' partials w.r.t. their nine per-wheel inputs, once (they do not carry
    # the parameter tangents: a Jacobian's p directions cost per-wheel arithmetic only). In a
    # large batch they go over groups of wheels whose node values fit in cache.
    inp, d_inp = jax.jvp(lambda *a: inputs(*a, z), (wheel, soil, angles, s),
                         (d_wheel, d_soil, d_angles, d_s))
    _, d_inp_z = jax.jvp(lambda zz: inputs(wheel, soil, angles, s, zz), (z,),
                         (jnp.ones_like(z),))
    if z.size * 4 * quadrature.order > 2 * _TANGENT_NODES:
        group = max(1, _TANGENT_NODES // (4 * quadrature.order))
        group = -(-z.size // -(-z.size // group))   # equal groups: little padding
        integrals, sens = _map_in_groups(lambda a: _arc_sensitivities(a[0], quadrature),
                                         (inp,), group, z.shape)
    else:
        integrals, sens = _arc_sensitivities(inp, quadrature)

    def change(d):   # (dIx, dIz, dIt) for a change d of the inputs
        return tuple(sum(getattr(sens, f)[c] * getattr(d, f) for f in _ArcInputs._fields)
                     for c in range(3))

    _, d_p = jax.jvp(lambda wh, an, ss, ii: assemble(wh, an, ss, z, ii),
                     (wheel, angles, s, integrals), (d_wheel, d_angles, d_s, change(d_inp)))
    _, d_z = jax.jvp(lambda zz, ii: assemble(wheel, angles, s, zz, ii), (z, integrals),
                     (jnp.ones_like(z), change(d_inp_z)))
    slope = d_z.vertical_force
    ok = slope != 0
    dz = jnp.where(ok, (d_w - d_p.vertical_force) / jnp.where(ok, slope, 1.0), 0.0)
    total = {f: getattr(d_p, f) + getattr(d_z, f) * dz
             for f in ("drawbar_pull", "torque", "theta_f", "theta_m", "theta_r")}
    discrete = np.zeros(np.shape(z), jax.dtypes.float0)
    tangent = Solution(sinkage=dz, vertical_force=d_w, residual=jnp.zeros_like(z),
                       iterations=discrete, converged=discrete, status=discrete, **total)
    return sol, tangent


_solve_jit = jax.jit(_solve, static_argnames=("quadrature", "rtol", "max_steps", "implicit"))


def solve(wheel: Wheel, soil: Soil, angles: ContactAngles, load, slip, *,
          quadrature: Quadrature = DEFAULT_QUADRATURE, rtol: float | None = None,
          max_steps: int = 60, throw: bool = True, sinkage_guess=None) -> Solution:
    """Steady-state rigid wheel: sinkage from Fz(z) = W, then forces and angles (eqs. 1–15).

    **Arguments:**

    - `wheel`, `soil`, `angles`: parameter pytrees; leaves, `load` [N] and `slip` [-] broadcast.
    - `quadrature`: static node setting; `rtol`: |Fz − W| ≤ rtol·W (default 1e-10 in float64,
      1.5e-5 in float32); `max_steps`: iteration cap.
    - `throw`: on concrete (non-traced) results, raise `SinkageError` for entries that did not
      converge. Under `jit` nothing can raise: inspect `converged` / `status`.
    - `sinkage_guess`: warm start [m], e.g. the previous time step's sinkage inside a vehicle
      simulation (broadcasts; entries that are NaN or ≤ 0 fall back to eq. 13). It changes
      the iterations, not the answer (to the solver tolerance) nor its derivatives.

    Sinkage is found by a bracketed solve on [0, r] started from eq. 13 (a power-law Newton step,
    then secant and inverse quadratic interpolation steps) and differentiated
    implicitly with `jax.lax.custom_root`: dz/dp = −(∂Fz/∂p)/(∂Fz/∂z), never through the
    iterations. A load above `load_capacity` (Fz at z = r) returns `converged=False`, status 1,
    and the finite forces at z = r.
    """
    check_inputs(wheel, soil, angles, slip=slip, load=load)
    sol = _solve_jit(wheel, soil, angles, load, slip, quadrature, rtol, max_steps,
                     sinkage_guess=sinkage_guess)
    if throw and not isinstance(sol.converged, jax.core.Tracer):
        _raise_if_failed(sol, wheel, soil, angles, load, slip)
    return sol


def _raise_if_failed(sol, wheel, soil, angles, load, slip):
    conv = np.asarray(sol.converged)
    if conv.all():
        return
    status = np.asarray(sol.status)
    idx = tuple(int(i) for i in np.argwhere(~conv)[0])
    shape = conv.shape
    pick = lambda x: float(np.broadcast_to(np.asarray(x), shape)[idx])  # noqa: E731
    where = f" at index {idx}" if shape else ""
    n_bad = int((~conv).sum())
    more = f" ({n_bad} of {conv.size} entries failed)" if conv.size > 1 else ""
    if status[idx] == OVER_CAPACITY:
        capacity = pick(load_capacity(wheel, soil, angles, slip))
        raise SinkageError(
            f"no sinkage below the wheel radius carries load={pick(load):.6g} N at "
            f"slip={pick(slip):.6g}{where}: the largest load this soil carries at that slip is "
            f"{capacity:.6g} N (Fz at z = r){more}. Use a wider/larger wheel, a "
            "lighter load, or solve(..., throw=False) and read `converged`.")
    if status[idx] == STALLED:
        raise SinkageError(
            f"sinkage solve stopped short of rtol for load={pick(load):.6g} N at "
            f"slip={pick(slip):.6g}{where}: residual {pick(sol.residual):.3g} N is the "
            f"quadrature's rounding{more}; use a larger rtol (default 1e-10 in float64).")
    raise SinkageError(
        f"sinkage solve did not converge for load={pick(load):.6g} N at slip={pick(slip):.6g}"
        f"{where}: residual {pick(sol.residual):.3g} N after {int(np.asarray(sol.iterations)[idx])}"
        f" steps{more}.")


@functools.partial(jax.jit, static_argnames=("quadrature",))
def _load_capacity(wheel, soil, angles, slip, quadrature):
    wheel, soil, angles, (s,) = _params(wheel, soil, angles, slip)
    return _vertical_force(wheel, soil, angles, wheel.radius, s, quadrature)


def load_capacity(wheel: Wheel, soil: Soil, angles: ContactAngles, slip, *,
                  quadrature: Quadrature = DEFAULT_QUADRATURE) -> jax.Array:
    """Largest load [N] the soil carries with the sinkage below the wheel radius: Fz(z = r).

    Fz(z) increases on [0, r] (it peaks near z ≈ 1.8 r), so loads above this have no
    solution in `solve`. Depends on slip through the shear term of eq. (11).
    """
    check_inputs(wheel, soil, angles, slip=slip)
    return _load_capacity(wheel, soil, angles, slip, quadrature)
