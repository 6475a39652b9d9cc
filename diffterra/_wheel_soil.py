"""Bekker–Wong rigid wheel on deformable soil: parameters, contact stresses and forces.

Equation numbers refer to Wang, Shen, Yang, Cao (2026), *Parameters Identification of
Tire–Clay Contact Angle Based on Numerical Simulation*, Machines 14(2):139, section 2.
SI units throughout: lengths in m, stresses in Pa, forces in N, angles in rad.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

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
    x = jnp.clip(sinkage / (2.0 * radius), 0.0, 1.0)
    return 2.0 * jnp.arcsin(_safe_sqrt(x))


def _rim_trig(sin_tf, cos_tf, d):
    """Trigonometry of the rim point θ = θf − d [rad] from one sine evaluation.

    Returns (cos θ − cos θf, sin θf − sin θ, cos θ, sin θ), written through half-angle
    identities so that the two differences are free of cancellation near the entry point
    (cos θ − cos θf = 2 sin(θf − d/2) sin(d/2)) and only sin(d/2) is transcendental; its
    cosine follows from a square root with the sign of cos(d/2).
    """
    half = 0.5 * d
    sh = jnp.sin(half)
    ch = jnp.where(jnp.abs(half) <= 0.5 * jnp.pi, 1.0, -1.0) * jnp.sqrt(
        jnp.maximum(1.0 - sh * sh, 0.0))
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
    xp = jnp.where(pos, x, 0.0)
    xn = jnp.where(pos, 0.0, x)
    return jnp.where(pos, -jnp.expm1(-xp), jnp.expm1(xn))


def _stress_modulus(wheel, soil):
    """r^n (kc/b + kφ) [Pa]: σ = r^n (kc/b + kφ) (cos θ − cos θf)^n (eqs. 1 and 9)."""
    return wheel.radius**soil.n * (soil.kc / wheel.width + soil.kphi)


def _shear_stress(soil, sigma, j):
    """Janosi–Hanamoto shear stress τ [Pa] (eq. 3), odd in the shear displacement j [m]."""
    return (soil.c + sigma * jnp.tan(soil.phi)) * _shear_mobilisation(j / soil.K)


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
    theta_f, theta_m, theta_r = _angles(wheel, angles, z, s)
    sin_tf, cos_tf = jnp.sin(theta_f), jnp.cos(theta_f)
    d = theta_f - theta  # angular distance from the entry point
    span_f = theta_f - theta_m
    span_r = theta_m - theta_r
    # rear part: θe = θf − (θ − θr)(θf − θm)/(θm − θr), i.e. a distance from θf that runs 0 → span_f
    safe_span_r = jnp.where(span_r > 0, span_r, 1.0)
    d_e = jnp.where(span_r > 0, (theta - theta_r) / safe_span_r, 0.0) * span_f
    gap_front, sin_gap, _, _ = _rim_trig(sin_tf, cos_tf, d)
    gap_rear = _rim_trig(sin_tf, cos_tf, d_e)[0]
    gap = jnp.where(theta >= theta_m, gap_front, gap_rear)
    sigma = _stress_modulus(wheel, soil) * _safe_pow(gap, soil.n)
    j = wheel.radius * (d - _slip_velocity_ratio(s) * sin_gap)
    tau = _shear_stress(soil, sigma, j)
    inside = (theta <= theta_f) & (theta >= theta_r)
    return jnp.where(inside, sigma, 0.0), jnp.where(inside, tau, 0.0)


_COMPONENTS = ("x", "z", "t")


def _arc_integrals(wheel, soil, angles, z, s, quadrature: Quadrature, components=_COMPONENTS):
    """∫ over [θr, θf] of (τcosθ − σsinθ, σcosθ + τsinθ, τ) dθ, plus the three angles.

    `components` (static) picks which of the three ("x", "z", "t") to return, stacked on a
    leading axis. Returning one stacked array keeps XLA's CPU backend to a single fused
    pass; three separate outputs split it into ~100 kernels (measured 4x slower).

    Inputs are already broadcast to one shape. Both pieces are integrated in u ∈ [0, 1]
    measured from their singular end (see `_quadrature`): on [θm, θf] θ = θf − u(θf − θm), on
    [θr, θm] θ = θr + u(θm − θr) whose equivalent angle θe = θf − u(θf − θm) is the front node
    itself, so the (cos − cos θf)^n factor is shared and the θm = θr division never appears.
    """
    theta_f, theta_m, theta_r = _angles(wheel, angles, z, s)
    span_f, span_r = theta_f - theta_m, theta_m - theta_r
    span_fr = theta_f - theta_r
    sin_tf, cos_tf = jnp.sin(theta_f), jnp.cos(theta_f)
    kappa = _slip_velocity_ratio(s)
    modulus = _stress_modulus(wheel, soil)

    def integrands(d, gap=None):
        gap_d, sin_gap, cos_t, sin_t = _rim_trig(sin_tf, cos_tf, d)
        sigma = modulus * _safe_pow(gap_d if gap is None else gap, soil.n)
        j = wheel.radius * (d - kappa * sin_gap)
        tau = _shear_stress(soil, sigma, j)
        parts = {"x": tau * cos_t - sigma * sin_t, "z": sigma * cos_t + tau * sin_t, "t": tau}
        return [parts[c] for c in components], gap_d

    # Nodes are visited in blocks of `quadrature.block`, unrolled inside a block and looped over
    # blocks with `lax.scan`: every operation stays elementwise over the batch, so XLA fuses a
    # block into one pass without materialising (batch, nodes) arrays (measured 5-10x faster
    # on CPU than a trailing node axis), while the scan keeps trace and compile time bounded.
    u_np, w_np = quadrature.nodes()
    block = quadrature.block_size
    u_blocks = jnp.asarray(u_np.reshape(-1, block), z.dtype)
    w_blocks = jnp.asarray(w_np.reshape(-1, block), z.dtype)

    def add_block(acc, uw):
        u_b, w_b = uw
        front_acc, rear_acc = acc
        for i in range(block):
            front, gap_front = integrands(u_b[i] * span_f)  # d = θf − θ; = θf − θe on the rear
            rear, _ = integrands(span_fr - u_b[i] * span_r, gap=gap_front)
            front_acc = front_acc + w_b[i] * jnp.stack(front)
            rear_acc = rear_acc + w_b[i] * jnp.stack(rear)
        return (front_acc, rear_acc), None

    zero = jnp.zeros((len(components),) + z.shape, z.dtype)
    if u_blocks.shape[0] == 1:
        (front_sum, rear_sum), _ = add_block((zero, zero), (u_blocks[0], w_blocks[0]))
    else:
        (front_sum, rear_sum), _ = jax.lax.scan(add_block, (zero, zero), (u_blocks, w_blocks))
    integrals = span_f * front_sum + span_r * rear_sum
    return integrals, (theta_f, theta_m, theta_r)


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
    rb = wheel.radius * wheel.width
    return Forces(
        sinkage=z,
        drawbar_pull=rb * ix,
        vertical_force=rb * iz if vertical_force is None else vertical_force,
        torque=wheel.radius * rb * it,
        theta_f=theta_f,
        theta_m=theta_m,
        theta_r=theta_r,
    )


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
    from ._checks import check_inputs

    check_inputs(wheel, soil, angles, slip=slip, sinkage=sinkage)
    return _forces_jit(wheel, soil, angles, sinkage, slip, quadrature)
