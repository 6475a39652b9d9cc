"""Bekker–Wong rigid wheel on deformable soil: parameters, contact stresses and forces.

Equation numbers refer to Wang, Shen, Yang, Cao (2026), *Parameters Identification of
Tire–Clay Contact Angle Based on Numerical Simulation*, Machines 14(2):139, section 2.
SI units throughout: lengths in m, stresses in Pa, forces in N, angles in rad.
"""

from __future__ import annotations

import dataclasses
import functools
import typing

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ._checks import check_inputs
from ._quadrature import DEFAULT_QUADRATURE, Quadrature


def _pytree_dataclass(cls):
    """A frozen dataclass whose fields are all pytree leaves (traced parameters)."""
    return jax.tree_util.register_dataclass(dataclasses.dataclass(frozen=True)(cls))


@_pytree_dataclass
class Wheel:
    """Rigid wheel.

    - `radius`: wheel radius r [m].
    - `width`: contact width b [m] (the b in kc/b of eq. (1)).
    """

    radius: ArrayLike  # m
    width: ArrayLike  # m


@_pytree_dataclass
class Soil:
    """Bekker pressure–sinkage (eq. 1) and Janosi–Hanamoto shear (eq. 3) parameters.

    - `kc`: cohesive modulus of deformation [N/m^(n+1)].
    - `kphi`: frictional modulus of deformation [N/m^(n+2)].
    - `n`: sinkage exponent [-].
    - `c`: cohesion [Pa].
    - `phi`: internal friction angle [rad].
    - `K`: shear deformation modulus [m].
    """

    kc: ArrayLike  # N/m^(n+1)
    kphi: ArrayLike  # N/m^(n+2)
    n: ArrayLike  # -
    c: ArrayLike  # Pa
    phi: ArrayLike  # rad
    K: ArrayLike  # m


@_pytree_dataclass
class ContactAngles:
    """Wong–Reece contact-angle coefficients (eqs. 6–7), all dimensionless.

    θm = (a0 + a1 s) θf  (maximum normal stress) and θr = (b0 + b1 s) θf (exit, < 0 behind
    the vertical). Wong and Reece's ranges: 0 ≤ a0, a1, a0 + a1 ≤ 1 and −1 ≤ b1 ≤ 0.
    """

    a0: ArrayLike = 0.4
    a1: ArrayLike = 0.3
    b0: ArrayLike = 0.0
    b1: ArrayLike = 0.0


@_pytree_dataclass
class Forces:
    """Wheel forces at one operating point (per wheel, SI).

    - `sinkage`: z [m]; `drawbar_pull`: Fx [N] (eq. 10, positive forward);
      `vertical_force`: Fz [N] (eq. 11); `torque`: T [N·m] the soil resists with;
    - `theta_f`, `theta_m`, `theta_r`: entry, maximum-stress and exit angles [rad] (eqs. 5–7).
    """

    sinkage: jax.Array
    drawbar_pull: jax.Array
    vertical_force: jax.Array
    torque: jax.Array
    theta_f: jax.Array
    theta_m: jax.Array
    theta_r: jax.Array


# ----------------------------------------------------------------------------------------------
# Safe elementary pieces (double-`where`, so that gradients stay finite at the singular points).


def _safe_pow(x, p):
    """x^p for x ≥ 0, equal to 0 at x ≤ 0, with finite gradients there (also for p < 1)."""
    positive = x > 0
    xs = jnp.where(positive, x, 1.0)
    return jnp.where(positive, jnp.exp(p * jnp.log(xs)), 0.0)


def _safe_sqrt(x):
    return _safe_pow(x, 0.5)


def _float_dtype(*xs):
    return jnp.result_type(*xs, 0.0)


def _broadcast(*xs):
    """Broadcast all inputs to one floating array shape and dtype."""
    xs = [jnp.asarray(x) for x in xs]
    dtype = _float_dtype(*xs)
    shape = jnp.broadcast_shapes(*(x.shape for x in xs))
    return [jnp.broadcast_to(x.astype(dtype), shape) for x in xs]


def entry_angle(sinkage, radius):
    """Entry angle θf = arccos(1 − z/r) [rad] (eq. 5), written as 2·asin(√(z/2r)).

    The arcsine form keeps full relative precision at small sinkage. Sinkage is clipped to
    [0, 2r]; at z = 0 the value is 0 with a finite (zero) gradient instead of NaN.
    """
    return _entry_angle_of(jnp.clip(sinkage / (2.0 * radius), 0.0, 1.0))


#: odd polynomial for sin x on |x| <= π/4: sin x ≈ x + x³ (S1 + x² (S2 + … + x² S6)), the
#: coefficients of fdlibm's k_sin.c (Sun Microsystems, 1993; below 1 ulp in float64 there);
#: float32 takes the first four
_SIN_COEFFICIENTS = (-1.66666666666666324348e-01, 8.33333333332248946124e-03,
                     -1.98412698298579493134e-04, 2.75573137070700676789e-06,
                     -2.50507602534068634195e-08, 1.58969099521155010221e-10)


def _sin_cos_quarter(x):
    """sin x and cos x for |x| <= π/4 [rad]: a polynomial sine, cos x = √(1 − sin² x).

    XLA's CPU sine is a scalar library call (~14 ns an element in float64 on the 2-core CI
    machine against ~1.5 ns for a vectorised multiply–add, ad hoc timings of jitted
    snippets); on the quadrature nodes of the contact arc the polynomial is vectorised (the
    solve's speed: benchmarks/bench_bekker_wong.py).
    """
    coefficients = _SIN_COEFFICIENTS[:6 if jnp.dtype(x.dtype).itemsize == 8 else 4]
    x2 = x * x
    p = coefficients[-1]
    for c in coefficients[-2::-1]:
        p = c + x2 * p
    s = x + x * x2 * p
    return s, jnp.sqrt(1.0 - s * s)


def _half_angle(d):
    """sin(d/2), cos(d/2) for any d [rad]: d is reduced to |d| <= 2π (period 4π), then
    sin and cos of d/8 (|d/8| <= π/4) are doubled twice."""
    d = d - (4.0 * np.pi) * jnp.round(d / (4.0 * np.pi))
    s, c = _sin_cos_quarter(0.125 * d)
    for _ in range(2):   # sin 2a = 2 sin a cos a, cos 2a = (cos a − sin a)(cos a + sin a)
        s, c = 2.0 * s * c, (c - s) * (c + s)
    return s, c


def _library_half_angle(d):
    """sin(d/2), cos(d/2) from the library sine (fewer operations to trace and compile than
    `_half_angle`: for per-wheel values, not per-node ones)."""
    half = 0.5 * d
    sh = jnp.sin(half)
    ch = jnp.where(jnp.abs(half) <= 0.5 * jnp.pi, 1.0, -1.0) * jnp.sqrt(
        jnp.maximum(1.0 - sh * sh, 0.0))
    return sh, ch


def _rim_trig(sin_tf, cos_tf, d, half_angle=_half_angle):
    """Trigonometry of the rim point θ = θf − d [rad] from the half angle d/2.

    Returns (cos θ − cos θf, sin θf − sin θ, cos θ, sin θ), written through half-angle
    identities so that the two differences are free of cancellation near the entry point
    (cos θ − cos θf = 2 sin(θf − d/2) sin(d/2)); sin(d/2) and cos(d/2) come from
    `half_angle` (the polynomial `_half_angle` on the quadrature nodes).
    """
    sh, ch = half_angle(d)
    sin_mid = sin_tf * ch - cos_tf * sh  # sin(θf − d/2)
    cos_mid = cos_tf * ch + sin_tf * sh  # cos(θf − d/2)
    cos_d = 1.0 - 2.0 * sh * sh
    sin_d = 2.0 * sh * ch
    cos_theta = cos_tf * cos_d + sin_tf * sin_d
    sin_theta = sin_tf * cos_d - cos_tf * sin_d
    return 2.0 * sin_mid * sh, 2.0 * cos_mid * sh, cos_theta, sin_theta


def _slip_velocity_ratio(slip):
    """v/(rω) as it enters eq. (4): 1 − s when driving (s ≥ 0), 1/(1 + s) when skidding."""
    skid = slip < 0
    s_skid = jnp.where(skid, slip, 0.0)
    return jnp.where(skid, 1.0 / (1.0 + s_skid), 1.0 - slip)


def _shear_mobilisation(x):
    """(1 − e^(−|x|)) sign(x): eq. (3)'s factor made odd in j, smooth with slope 1 at x = 0."""
    pos = x >= 0
    m = jnp.expm1(jnp.where(pos, -x, x))   # e^(−|x|) − 1: one exponential a node, slope ∓1
    return jnp.where(pos, -m, m)


def _stress_modulus(wheel, soil):
    """r^n (kc/b + kφ) [Pa]: σ = r^n (kc/b + kφ) (cos θ − cos θf)^n (eqs. 1 and 9)."""
    return wheel.radius**soil.n * (soil.kc / wheel.width + soil.kphi)


def _angles(wheel, angles, sinkage, slip):
    theta_f = entry_angle(sinkage, wheel.radius)
    theta_m = (angles.a0 + angles.a1 * slip) * theta_f
    theta_r = (angles.b0 + angles.b1 * slip) * theta_f
    return theta_f, theta_m, theta_r


def _params(wheel, soil, angles, *extra):
    leaves = [wheel.radius, wheel.width, soil.kc, soil.kphi, soil.n, soil.c, soil.phi, soil.K,
              angles.a0, angles.a1, angles.b0, angles.b1, *extra]
    leaves = _broadcast(*leaves)
    w = Wheel(*leaves[0:2])
    so = Soil(*leaves[2:8])
    an = ContactAngles(*leaves[8:12])
    return w, so, an, leaves[12:]


def contact_stresses(wheel: Wheel, soil: Soil, angles: ContactAngles, sinkage, slip, theta):
    """Normal and shear stress on the rim, σ(θ) and τ(θ) [Pa], at rim angles θ [rad].

    Eq. (9) with the equivalent angle θe of eq. (8) on the rear part, eq. (3) with the shear
    displacement of eq. (4). Zero outside the contact arc [θr, θf]. `theta` broadcasts with
    the parameters.
    """
    wheel, soil, angles, (z, s, theta) = _params(wheel, soil, angles, sinkage, slip, theta)
    theta_f, _, theta_r = _angles(wheel, angles, z, s)
    sigma, tau, _, _ = _rim_stresses(theta_f - theta, _rim_constants(wheel, soil, angles, z, s))
    inside = (theta <= theta_f) & (theta >= theta_r)
    return jnp.where(inside, sigma, 0.0), jnp.where(inside, tau, 0.0)


class _ArcInputs(typing.NamedTuple):
    """The per-wheel values the contact-arc integrals depend on (eqs. 1–9): the geometry
    (x = z/2r, θm, θr) and the stress law. Everything the quadrature reads comes from these,
    so the arc integrals' derivatives w.r.t. any parameter follow from their partials w.r.t.
    these nine (`_arc_sensitivities`)."""

    x: jax.Array           # z/(2r) [-], clipped to [0, 1]: cos θf = 1 − 2x (eq. 5)
    theta_m: jax.Array     # θm [rad] (eq. 6)
    theta_r: jax.Array     # θr [rad] (eq. 7)
    modulus: jax.Array     # r^n (kc/b + kφ) [Pa]
    n: jax.Array           # sinkage exponent [-]
    cohesion: jax.Array    # c [Pa]
    friction: jax.Array    # tan φ [-]
    shear_scale: jax.Array  # r/K [-]
    kappa: jax.Array       # v/(rω) [-] (`_slip_velocity_ratio`)


def _arc_inputs(wheel, soil, angles, z, s):
    """`_ArcInputs` at sinkage z [m] and slip s (inputs broadcast to one shape)."""
    _, theta_m, theta_r = _angles(wheel, angles, z, s)
    return _ArcInputs(
        x=jnp.clip(z / (2.0 * wheel.radius), 0.0, 1.0), theta_m=theta_m, theta_r=theta_r,
        modulus=_stress_modulus(wheel, soil), n=soil.n, cohesion=soil.c,
        friction=jnp.tan(soil.phi), shear_scale=wheel.radius / soil.K,
        kappa=_slip_velocity_ratio(s))


class _RimConstants(typing.NamedTuple):
    """Per-wheel values that the stresses at each rim point read (eqs. 3, 4, 8, 9),
    computed once per wheel and expanded to the quadrature nodes."""

    sin_tf: jax.Array      # sin θf [-]
    cos_tf: jax.Array      # cos θf [-]
    span_f: jax.Array      # θf − θm [rad]
    span: jax.Array        # θf − θr [rad]
    rear_scale: jax.Array  # (θf − θm)/(θm − θr) [-] (eq. 8), 0 for an empty rear part
    modulus: jax.Array     # r^n (kc/b + kφ) [Pa]
    n: jax.Array           # sinkage exponent [-]
    cohesion: jax.Array    # c [Pa]
    friction: jax.Array    # tan φ [-]
    shear_scale: jax.Array  # r/K [-]: j/K = (r/K)·(d − κ(sin θf − sin θ))
    kappa: jax.Array       # v/(rω) [-] (`_slip_velocity_ratio`)


def _entry_angle_of(x):
    """θf = 2 asin(√x) [rad] from x = z/(2r) ∈ [0, 1] (eq. 5; as `entry_angle`)."""
    return 2.0 * jnp.arcsin(_safe_sqrt(x))


def _constants_of(inp: _ArcInputs) -> _RimConstants:
    """`_RimConstants` from `_ArcInputs`: sin θf and cos θf from eq. 5 by algebra (with
    x = z/(2r), cos θf = 1 − 2x and sin θf = 2 √(x (1 − x))), without a library sine."""
    theta_f = _entry_angle_of(inp.x)
    span_f, span_r = theta_f - inp.theta_m, inp.theta_m - inp.theta_r
    rear_ok = span_r > 0
    return _RimConstants(
        sin_tf=2.0 * _safe_sqrt(inp.x * (1.0 - inp.x)), cos_tf=1.0 - 2.0 * inp.x,
        span_f=span_f, span=theta_f - inp.theta_r,
        rear_scale=jnp.where(rear_ok, span_f / jnp.where(rear_ok, span_r, 1.0), 0.0),
        modulus=inp.modulus, n=inp.n, cohesion=inp.cohesion, friction=inp.friction,
        shear_scale=inp.shear_scale, kappa=inp.kappa)


def _rim_constants(wheel, soil, angles, z, s):
    """`_RimConstants` at sinkage z [m] and slip s (inputs broadcast to one shape)."""
    return _constants_of(_arc_inputs(wheel, soil, angles, z, s))


def _rim_stresses(d, k: _RimConstants):
    """σ, τ [Pa] and cos θ, sin θ at arc distances d = θf − θ [rad] (eqs. 3, 4, 8, 9), with
    the per-wheel constants `k` shaped like d.

    On the rear part (d > θf − θm) the equivalent angle of eq. (8) is
    θf − θe = (D − d)·(θf − θm)/(θm − θr) with D = θf − θr; `rear_scale` is that ratio.
    """
    _, sin_gap, cos_t, sin_t = _rim_trig(k.sin_tf, k.cos_tf, d)
    d_e = jnp.where(d <= k.span_f, d, (k.span - d) * k.rear_scale)  # θf − θ, or θf − θe
    gap = _rim_trig(k.sin_tf, k.cos_tf, d_e)[0]
    sigma = k.modulus * _safe_pow(gap, k.n)
    # eq. (3) with j of eq. (4): τ = (c + σ tan φ)(1 − e^(−j/K)), odd in j
    tau = (k.cohesion + sigma * k.friction) * _shear_mobilisation(
        k.shear_scale * (d - k.kappa * sin_gap))
    return sigma, tau, cos_t, sin_t


_COMPONENTS = ("x", "z", "t")

#: the stress-law fields of `_ArcInputs` whose partials `_rim_stress_partials` gives per node
#: (none of them moves the quadrature nodes)
_STRESS_LAW = ("modulus", "n", "cohesion", "friction", "shear_scale", "kappa")


def _rim_stress_partials(d, k: _RimConstants):
    """`_rim_stresses` and the partial derivatives of σ and τ [Pa per unit of each] w.r.t.
    the stress-law constants `_STRESS_LAW` at fixed nodes d, by hand:

        σ = M g^n (g = cos θe − cos θf),  τ = (c + σ tan φ) m(a),  a = (r/K)(d − κ(sin θf − sin θ)),

    with m(a) = (1 − e^(−|a|)) sign a and m′(a) = e^(−|a|): ∂σ/∂M = g^n, ∂σ/∂n = σ ln g
    (0 where g = 0), ∂τ/∂σ = m tan φ, ∂τ/∂c = m, ∂τ/∂tan φ = σ m,
    ∂τ/∂(r/K) = (c + σ tan φ) m′ a/(r/K), ∂τ/∂κ = −(c + σ tan φ) m′ (r/K)(sin θf − sin θ).

    Returns (σ, τ, cos θ, sin θ, {field: (∂σ, ∂τ)}) with ∂σ None where it is zero.
    """
    _, sin_gap, cos_t, sin_t = _rim_trig(k.sin_tf, k.cos_tf, d)
    d_e = jnp.where(d <= k.span_f, d, (k.span - d) * k.rear_scale)
    gap = _rim_trig(k.sin_tf, k.cos_tf, d_e)[0]
    positive = gap > 0
    log_gap = jnp.log(jnp.where(positive, gap, 1.0))
    power = jnp.where(positive, jnp.exp(k.n * log_gap), 0.0)        # g^n (`_safe_pow`)
    sigma = k.modulus * power
    lever = d - k.kappa * sin_gap
    arg = k.shear_scale * lever
    pos = arg >= 0
    m1 = jnp.expm1(jnp.where(pos, -arg, arg))                       # e^(−|a|) − 1
    mob = jnp.where(pos, -m1, m1)                                   # `_shear_mobilisation`
    strength = k.cohesion + sigma * k.friction
    tau = strength * mob
    slope = strength * (m1 + 1.0)                                   # (c + σ tan φ) m′(a)
    d_sigma_n = sigma * jnp.where(positive, log_gap, 0.0)
    partials = {"modulus": (power, k.friction * mob * power),
                "n": (d_sigma_n, k.friction * mob * d_sigma_n),
                "cohesion": (None, mob), "friction": (None, sigma * mob),
                "shear_scale": (None, slope * lever),
                "kappa": (None, -slope * k.shear_scale * sin_gap)}
    return sigma, tau, cos_t, sin_t, partials


def _shear_sign_changes(sin_tf, cos_tf, kappa, span, steps=10):
    """Distances d = θf − θ [rad] in (0, span) where the shear displacement of eq. (4)
    changes sign: at most two, returned as (d1, d2) with NaN-free fill values (`span`) where
    there is none. Driving (κ = v/rω ≤ 1) never changes sign.

    j/r = g(d) = d − κ (sin θf − sin(θf − d)), g(0) = 0, g'(d) = 1 − κ cos θ. For κ > 1 the
    stationary points are θ = ±θc, θc = arccos(1/κ), so g is monotone on θ ∈ [θc, θf] (no root
    besides d = 0), on [−θc, θc] (decreasing in d) and on θ < −θc (increasing in d): each of the
    last two holds at most one root, found by Newton safeguarded by bisection. The
    integrand is continuous at the roots, so no gradient is needed (`stop_gradient`).
    """
    sin_tf, cos_tf, kappa, span = (jax.lax.stop_gradient(x) for x in (sin_tf, cos_tf, kappa,
                                                                       span))
    skid = kappa > 1
    theta_c = jnp.arccos(jnp.where(skid, 1.0 / jnp.where(skid, kappa, 1.0), 1.0))
    theta_f = jnp.arctan2(sin_tf, cos_tf)

    def g(d):
        return d - kappa * _rim_trig(sin_tf, cos_tf, d, _library_half_angle)[1]

    def root(lo, hi, decreasing):
        lo = jnp.clip(lo, 0.0, span)
        hi = jnp.clip(hi, 0.0, span)
        sign = jnp.where(decreasing, 1.0, -1.0)  # sign·g > 0 at lo, < 0 at hi when a root
        exists = skid & (hi > lo) & (sign * g(lo) > 0) & (sign * g(hi) < 0)

        tol = 16 * jnp.finfo(lo.dtype).eps * span

        def newton(_, bracket):  # Newton, bisecting whenever the step leaves the bracket
            lo, hi, d = bracket
            _, sin_gap, cos_t, _ = _rim_trig(sin_tf, cos_tf, d, _library_half_angle)
            g_d = d - kappa * sin_gap
            above = sign * g_d > 0
            lo, hi = jnp.where(above, d, lo), jnp.where(above, hi, d)
            slope = 1.0 - kappa * cos_t
            ok = slope != 0
            d_new = d - g_d / jnp.where(ok, slope, 1.0)
            # A converged root sits on the bracket edge, and XLA may round g differently in the
            # sign test than in the step (measured): accept steps a few ulps outside the bracket.
            inside = (d_new >= lo - tol) & (d_new <= hi + tol)
            return lo, hi, jnp.where(ok & inside, d_new, 0.5 * (lo + hi))

        # a loop, not unrolled: the solve inlines this search five times, and each unrolled
        # copy cost tracing and compile time (benchmarks/bench_compile.py)
        _, _, d = jax.lax.fori_loop(0, steps, newton, (lo, hi, 0.5 * (lo + hi)))
        return jnp.where(exists, d, span), exists

    def both_roots(_):
        return (root(theta_f - theta_c, theta_f + theta_c, True),
                root(theta_f + theta_c, span, False))

    def none(_):
        no = (span, jnp.zeros(span.shape, bool))
        return no, no

    # Driving never changes sign: skip the search unless some entry skids (under vmap this
    # becomes a select and both run).
    return jax.lax.cond(jnp.any(skid), both_roots, none, None)


def _sort3(a, b, c):
    lo, hi = jnp.minimum(a, b), jnp.maximum(a, b)
    return jnp.minimum(lo, c), jnp.maximum(lo, jnp.minimum(hi, c)), jnp.maximum(hi, c)


def _flat_layout(order: int) -> bool:
    """Whether a large batch lays its nodes out as one axis of 4·order (else (4, order)).

    Measured (benchmarks/results/bekker_wong.md, batch 1000, against the (4, order) layout
    throughout): the fast rule's order 12 ran 1.9× faster in float32 this way, while orders 8
    and 16 ran at 0.4–0.5× (an axis of 12 does not fill the CPU's 8-wide float32 vectors, one
    of 48 does; 8 and 16 do either way)."""
    return order % 8 != 0

#: node values (wheels × nodes) from which `_materialise` pays: below it, recomputing the
#: stresses costs less than the loop's fixed overhead (a single wheel at the default rule has
#: 4 × 32 = 128 node values per pass, a batch of 32 wheels 4096)
_MATERIALISE_FROM = 4096


def _materialise(tree):
    """The arrays of `tree` (a pytree), kept as buffers that XLA computes once
    (`_materialise_leaves`)."""
    leaves, treedef = jax.tree.flatten(tree)
    return jax.tree.unflatten(treedef, _materialise_leaves(tuple(leaves)))


@jax.custom_jvp
def _materialise_leaves(values):
    """`values` (a tuple of arrays), kept as buffers that XLA computes once.

    Where several reductions read the same node values (σ, τ, cos θ, sin θ for Fx, Fz and T),
    XLA's CPU compiler fuses the producers into each reduction and so evaluates the stresses,
    with their exp, log and expm1, once per component (4–6× the cost of one component in ad
    hoc timings of the pass, seen as such in the compiled HLO); it also removes
    `jax.lax.optimization_barrier` on the CPU. A while loop is a fusion boundary it keeps:
    this one runs zero times (its trip count depends on the data, so the compiler cannot drop
    it). Identity for differentiation; the tangents are kept the same way (forward mode
    carries one per parameter direction, each read by every component)."""
    return _kept(values)


def _kept(values):
    """The zero-trip while loop of `_materialise` (no derivative rule of its own)."""
    start = jnp.isnan(values[0].reshape(-1)[0]).astype(jnp.int32)   # 0 or 1, never < 0
    _, values = jax.lax.while_loop(lambda c: c[0] < 0,
                                   lambda c: (c[0] + 1, tuple(-v for v in c[1])),
                                   (start, tuple(values)))
    return values


def _kept_linear(value):
    """`_kept` of one array as a linear map JAX can transpose (reverse mode): the identity
    written as a `custom_linear_solve` whose solves are `_kept`. One array at a time: a
    tangent that is a known constant (an instantiated zero) then stays out of the transpose."""
    return jax.lax.custom_linear_solve(lambda x: x, value,
                                       solve=lambda _, b: _kept((b,))[0],
                                       transpose_solve=lambda _, b: _kept((b,))[0])


@_materialise_leaves.defjvp
def _materialise_jvp(primals, tangents):
    return _kept(primals[0]), tuple(_kept_linear(t) for t in tangents[0])


def _integrands_at(d, k: _RimConstants, components, partials=False):
    """The integrands of eqs. (10)–(11) and of the torque at arc distances d = θf − θ,
    stacked on a leading axis in the order of `components` (`k` shaped like d).

    With `partials` (all three components), the rows that follow are the partials of the
    three integrands w.r.t. each field of `_STRESS_LAW` in turn (`_rim_stress_partials`)."""
    if not partials:
        sigma, tau, cos_t, sin_t = _rim_stresses(d, k)
        if len(components) > 1 and sigma.size >= _MATERIALISE_FROM:
            # shared by the components: computed once, not once for each
            sigma, tau, cos_t, sin_t = _materialise((sigma, tau, cos_t, sin_t))
        parts = {"x": tau * cos_t - sigma * sin_t, "z": sigma * cos_t + tau * sin_t, "t": tau}
        return jnp.stack([parts[c] for c in components])
    sigma, tau, cos_t, sin_t, dd = _rim_stress_partials(d, k)
    if sigma.size >= _MATERIALISE_FROM:
        sigma, tau, cos_t, sin_t, dd = _materialise((sigma, tau, cos_t, sin_t, dd))

    def rows(ds, dt):   # the three integrands' change for (dσ, dτ)
        if ds is None:
            return [dt * cos_t, dt * sin_t, dt]
        return [dt * cos_t - ds * sin_t, ds * cos_t + dt * sin_t, dt]

    out = rows(sigma, tau)
    for field in _STRESS_LAW:
        out += rows(*dd[field])
    return jnp.stack(out)


def _arc_integrals(wheel, soil, angles, z, s, quadrature: Quadrature, components=_COMPONENTS):
    """∫ over [θr, θf] of (τcosθ − σsinθ, σcosθ + τsinθ, τ) dθ, plus the three angles.

    `components` (static) picks which of the three ("x", "z", "t") to return, stacked on a
    leading axis (the load balance needs only "z"). Inputs are already broadcast to one shape.
    """
    inp = _arc_inputs(wheel, soil, angles, z, s)
    angles_out = (_entry_angle_of(inp.x), inp.theta_m, inp.theta_r)
    return _integrals(inp, quadrature, components), angles_out


def _integrals(inp: _ArcInputs, quadrature: Quadrature, components=_COMPONENTS,
               partials=False):
    """The arc integrals of `components` at `inp` (`_arc_integrals`), stacked on a leading
    axis; with `partials`, followed by their partials w.r.t. `_STRESS_LAW` (`_integrands_at`).

    The arc, measured by d = θf − θ ∈ [0, D], is split at the θm kink and at the shear sign
    change d* into sub-pieces, each integrated with the end-clustered rule of `_quadrature`.
    On the rear part the equivalent angle of eq. (8) is θe = θf − (D − d)/(θm − θr)·(θf − θm),
    evaluated without dividing by a zero width.
    """
    k = _constants_of(inp)
    span_f, span = k.span_f, k.span

    (d1, ok1), (d2, ok2) = _shear_sign_changes(k.sin_tf, k.cos_tf, k.kappa, span)
    # a missing sign change becomes a plain split strictly inside the rear part, so that the
    # exit singularity always stays in the last sub-piece
    d1 = jnp.where(ok1, d1, span_f + (span - span_f) / 3.0)
    d2 = jnp.where(ok2, d2, span_f + 2.0 * (span - span_f) / 3.0)
    p1, p2, p3 = _sort3(span_f, d1, d2)
    # (start, end, rule) of each sub-piece in d: the clustered rule (0) starts at the singular
    # end, the interior pieces take plain Gauss–Legendre (1). The last piece runs backwards
    # from the exit; its length is taken oriented (span − p3, not |·|) so that the moving exit
    # end keeps its derivative f(D)·dD when the piece has zero width (θm = θr).
    pieces = ((jnp.zeros_like(p1), p1, 0), (p1, p2, 1), (p2, p3, 1), (span, p3, 0))
    starts = jnp.stack([p[0] for p in pieces], -1)  # (..., 4)
    ends = jnp.stack([p[1] for p in pieces], -1)
    lengths = jnp.stack([p1, p2 - p1, p3 - p2, span - p3], -1)
    u_np, w_np = quadrature.nodes()
    rules = np.array([p[2] for p in pieces])
    order = quadrature.order
    if inp.x.size * 4 * order >= _MATERIALISE_FROM and _flat_layout(order):
        # large batches at orders that are not a multiple of 8: pieces × nodes as one
        # trailing axis (..., 4N) (`_flat_layout`)
        u = jnp.asarray(u_np[rules].reshape(-1), inp.x.dtype)  # (4N,)
        w = jnp.asarray(w_np[rules].reshape(-1), inp.x.dtype)

        def per_node(x):   # (..., 4) -> (..., 4N)
            return jnp.repeat(x, order, axis=-1)

        d = per_node(starts) + u * per_node(ends - starts)
        weights = w * per_node(lengths)
        vals = _integrands_at(d, jax.tree.map(lambda x: x[..., None], k), components,
                              partials)
        integrals = jnp.sum(vals * weights, axis=-1)
    else:
        # Nodes on a trailing axis (..., piece, node). Against unrolling the node loop (one
        # fused kernel per block of nodes) this compiled several times faster with no loss
        # in batch throughput in development measurements on the 2-core CPU.
        u = jnp.asarray(u_np[rules], inp.x.dtype)  # (4, N)
        w = jnp.asarray(w_np[rules], inp.x.dtype)
        d = starts[..., None] + u * (ends - starts)[..., None]  # (..., 4, N)
        vals = _integrands_at(d, jax.tree.map(lambda x: x[..., None, None], k), components,
                              partials)
        integrals = jnp.sum(vals * (w * lengths[..., None]), axis=(-2, -1))
    return integrals


def _arc_sensitivities(inp: _ArcInputs, quadrature: Quadrature):
    """The three arc integrals (Ix, Iz, It) at `inp` and their partials w.r.t. each field of
    `_ArcInputs`, as (integrals, partials): `partials` an `_ArcInputs` whose fields are tuples
    (∂Ix, ∂Iz, ∂It) per wheel.

    Derivatives w.r.t. any parameter follow by the chain rule through `_arc_inputs`, a cheap
    per-wheel map: the quadrature's node values are differentiated in three directions only —
    the geometry (x, θm, θr), which moves the nodes — by forward mode, while the six stress-law
    partials come by hand from the same node values (`_rim_stress_partials`, one pass). A
    Jacobian w.r.t. p parameters then costs these passes once, not p tangent passes."""
    def of_geometry(x, theta_m, theta_r):
        return _integrals(inp._replace(x=x, theta_m=theta_m, theta_r=theta_r), quadrature)

    values = _integrals(inp, quadrature, _COMPONENTS, partials=True)
    geometry = (inp.x, inp.theta_m, inp.theta_r)
    # the three directions as one batched forward-mode pass (one traced copy to compile)
    unit = jnp.eye(3, dtype=inp.x.dtype)

    def along(e):
        return jax.jvp(of_geometry, geometry, tuple(jnp.broadcast_to(e[j], inp.x.shape)
                                                    for j in range(3)))[1]

    by_geometry = jax.vmap(along)(unit)   # (direction, component, ...)
    law = values[3:].reshape((len(_STRESS_LAW), 3) + values.shape[1:])
    partials = dict(zip(("x", "theta_m", "theta_r"), (tuple(g) for g in by_geometry)))
    partials.update({f: tuple(law[i]) for i, f in enumerate(_STRESS_LAW)})
    return tuple(values[:3]), _ArcInputs(**partials)


def _vertical_force(wheel, soil, angles, z, s, quadrature):
    """Fz [N] alone (eq. 11): the load-balance residual's one fused pass."""
    iz = _arc_integrals(wheel, soil, angles, z, s, quadrature, ("z",))[0][0]
    return wheel.radius * wheel.width * iz


def _forces(wheel, soil, angles, z, s, quadrature, vertical_force=None):
    """All `Forces`; with `vertical_force` given (known from the load balance) only Fx, T."""
    if vertical_force is None:
        (ix, iz, it), (theta_f, theta_m, theta_r) = _arc_integrals(
            wheel, soil, angles, z, s, quadrature)
    else:
        (ix, it), (theta_f, theta_m, theta_r) = _arc_integrals(
            wheel, soil, angles, z, s, quadrature, ("x", "t"))
        iz = None
    return _forces_of(wheel, z, (ix, iz, it), (theta_f, theta_m, theta_r), vertical_force)


def _forces_of(wheel, z, integrals, angles_out, vertical_force=None):
    """`Forces` from the arc integrals (Ix, Iz, It) and the angles (θf, θm, θr): Fx = rb Ix,
    Fz = rb Iz (or `vertical_force`, where known), T = r²b It (eqs. 10–11)."""
    ix, iz, it = integrals
    rb = wheel.radius * wheel.width
    theta_f, theta_m, theta_r = angles_out
    return Forces(sinkage=z, drawbar_pull=rb * ix,
                  vertical_force=rb * iz if vertical_force is None else vertical_force,
                  torque=wheel.radius * rb * it, theta_f=theta_f, theta_m=theta_m,
                  theta_r=theta_r)


@functools.partial(jax.jit, static_argnames=("quadrature",))
def _forces_jit(wheel, soil, angles, sinkage, slip, quadrature):
    wheel, soil, angles, (z, s) = _params(wheel, soil, angles, sinkage, slip)
    return _forces(wheel, soil, angles, z, s, quadrature)


def forces(wheel: Wheel, soil: Soil, angles: ContactAngles, sinkage, slip, *,
           quadrature: Quadrature = DEFAULT_QUADRATURE) -> Forces:
    """Drawbar pull, vertical force and torque at a given sinkage (eqs. 1–11).

    **Arguments:**

    - `wheel`, `soil`, `angles`: parameter pytrees (leaves may be arrays that broadcast).
    - `sinkage`: z [m]; `slip`: s in (−1, 1] (eq. 2; negative is skid).
    - `quadrature`: static node setting (see `Quadrature`).

    **Returns:** `Forces` with Fx = rb∫(τcosθ − σsinθ)dθ, Fz = rb∫(σcosθ + τsinθ)dθ and
    T = r²b∫τdθ over [θr, θf].
    """
    check_inputs(wheel, soil, angles, slip=slip, sinkage=sinkage)
    return _forces_jit(wheel, soil, angles, sinkage, slip, quadrature)
