"""diffterra inside a vehicle model: a rigid four-wheel vehicle on deformable soil.

- quasi-static: axle loads from the mass and the centre of gravity on a slope, the common slip
  that climbs a slope, and the steepest slope the vehicle climbs (all differentiable);
- dynamic: a longitudinal drive (vehicle mass, wheel inertia, motor torque schedule) stepped
  in `lax.scan`, differentiable end to end (`jax.grad` of the distance travelled w.r.t. the
  torque schedule and the soil parameters).

All four wheels are the same `Wheel`, driven through a locked drivetrain: one angular velocity
ω and one slip s for all of them (eq. 2). SI units: kg, m, s, N, N·m, rad.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ._quadrature import DEFAULT_QUADRATURE, Quadrature
from ._sinkage import _solve
from ._traction import SlipResult, _bracketed_root, _diagonal_solve, _golden_max
from ._wheel_soil import Wheel, _pytree_dataclass

GRAVITY = 9.81  # m/s²
#: skid is clipped here: s = −1 (a locked wheel) is outside the model's domain (eq. 4)
MIN_SLIP = -0.95


@_pytree_dataclass
class Vehicle:
    """Rigid four-wheel vehicle (all leaves are traced parameters).

    - `mass` [kg]; `wheelbase` L [m]; `cg_to_front` a [m]: horizontal distance from the front
      axle back to the centre of gravity; `cg_height` h [m] above the ground;
    - `wheel`: the `Wheel` on all four corners; `wheel_inertia` [kg·m²] per wheel, including
      the drivetrain inertia reflected to the wheel.
    """

    mass: jax.Array
    wheelbase: jax.Array
    cg_to_front: jax.Array
    cg_height: jax.Array
    wheel: Wheel
    wheel_inertia: jax.Array


def axle_loads(vehicle: Vehicle, slope=0.0):
    """Normal load per wheel [N] on the front and on the rear axle, on a slope α [rad]
    (climbing, quasi-static, no acceleration):

    W_front = m g (b cos α − h sin α)/(2L), W_rear = m g (a cos α + h sin α)/(2L), b = L − a.
    """
    m, L, a, h = vehicle.mass, vehicle.wheelbase, vehicle.cg_to_front, vehicle.cg_height
    b = L - a
    c, s = jnp.cos(slope), jnp.sin(slope)
    front = m * GRAVITY * (b * c - h * s) / (2.0 * L)
    rear = m * GRAVITY * (a * c + h * s) / (2.0 * L)
    return front, rear


def _axles(vehicle, soil, angles, slope, slip, quadrature, guess=None):
    """Solutions for the front and rear wheel, on a trailing axis of 2 (slip of any shape)."""
    front, rear = axle_loads(vehicle, slope)
    loads = jnp.stack([front, rear], axis=-1)
    return _solve(vehicle.wheel, soil, angles, loads, jnp.asarray(slip)[..., None], quadrature,
                  None, 60, sinkage_guess=guess)


def _total_pull(vehicle, soil, angles, slope, slip, quadrature):
    return 2.0 * jnp.sum(_axles(vehicle, soil, angles, slope, slip, quadrature).drawbar_pull,
                         axis=-1)


@_pytree_dataclass
class ClimbResult:
    """Common slip of the four wheels on a slope and the wheel states (front, rear)."""

    slip: jax.Array
    front: object
    rear: object
    converged: jax.Array


@functools.partial(jax.jit, static_argnames=("quadrature",))
def climb_slip(vehicle: Vehicle, soil, angles, slope, *,
               quadrature: Quadrature = DEFAULT_QUADRATURE) -> ClimbResult:
    """The common slip at which the four wheels' drawbar pull carries the vehicle up a slope
    α [rad] at constant speed: 2 Fx(s, W_front) + 2 Fx(s, W_rear) = m g sin α.

    Searched on [MIN_SLIP, s_peak] (s_peak: the slip of maximum total pull); `converged` is
    False when the slope is steeper than the vehicle can climb. Differentiable (implicit).
    """
    s_peak = _peak_slip(*jax.lax.stop_gradient((vehicle, soil, angles, slope)), quadrature)
    # from skid up to the peak: a gentle slope (or flat ground) needs a slightly negative slip,
    # since the rigid-wheel model already pulls at s = 0
    s, f_lo, f_peak, required = _slip_for_slope(vehicle, soil, angles, slope,
                                                jnp.full_like(s_peak, MIN_SLIP), s_peak,
                                                quadrature)
    sol = _axles(vehicle, soil, angles, slope, s, quadrature)
    front, rear = (jax.tree.map(lambda x, k=k: x[..., k], sol) for k in (0, 1))
    ok = (f_lo <= required) & (required <= f_peak) & jnp.all(sol.converged)
    return ClimbResult(slip=s, front=front, rear=rear, converged=ok)


def _slip_for_slope(vehicle, soil, angles, slope, lo, hi, quadrature):
    """The common slip in [lo, hi] where the total pull (increasing there) equals the slope
    force m g sin α, differentiated implicitly; with the total pulls at the ends (no
    derivative) and the slope force. Where [lo, hi] holds no root, the end nearer to one."""
    required = vehicle.mass * GRAVITY * jnp.sin(slope)

    def excess(s):
        return _total_pull(vehicle, soil, angles, slope, s, quadrature) - required

    # the search evaluates the ends itself (one traced copy of the axle solves) and returns
    # them as aux (no derivative)
    s, (f_lo, f_hi) = jax.lax.custom_root(
        excess, 0.5 * (lo + hi),
        lambda f, s0: _bracketed_root(f, lo, hi, 1e-12, 100, return_ends=True),
        _diagonal_solve, has_aux=True)
    f_lo, f_hi = jax.lax.stop_gradient((f_lo, f_hi))
    return s, f_lo + required, f_hi + required, required


def _peak_slip(vehicle, soil, angles, slope, quadrature):
    # the search interval takes the slope's shape, so that stacked trial slips broadcast
    # against a batch of slopes (as the outer root search evaluates two at once)
    lo = jnp.zeros(jnp.shape(slope), jnp.result_type(slope, 0.0))
    return _golden_max(lambda s: _total_pull(vehicle, soil, angles, slope, s, quadrature),
                       lo, lo + 1.0)


@functools.partial(jax.jit, static_argnames=("quadrature",))
def max_climb_slope(vehicle: Vehicle, soil, angles, *,
                    quadrature: Quadrature = DEFAULT_QUADRATURE):
    """The steepest slope α* [rad] the vehicle climbs: max over s of the total drawbar pull
    equals m g sin α*. Returns (α*, slip at α*).

    Differentiable w.r.t. every parameter: α* solves F(α) = max_s ΣFx(s, α) − m g sin α = 0, and
    by the envelope theorem dF/dp = ∂ΣFx/∂p at the optimal slip, so the inner maximiser
    needs no derivative; the outer root is differentiated implicitly. The slip at α* carries
    no derivative.
    """
    def excess(alpha):
        # the inner maximiser needs no derivative (envelope theorem): its inputs are cut from
        # the tangents, so no derivative is traced through the golden-section loop at all
        s_star = _peak_slip(*jax.lax.stop_gradient((vehicle, soil, angles, alpha)), quadrature)
        return (_total_pull(vehicle, soil, angles, alpha, s_star, quadrature)
                - vehicle.mass * GRAVITY * jnp.sin(alpha))

    # F decreases in α (loads fall as cos α, the required pull grows as sin α)
    alpha = jax.lax.custom_root(
        excess, jnp.asarray(0.3),
        lambda f, a0: _bracketed_root(lambda a: -f(a), jnp.zeros_like(a0),
                                      jnp.full_like(a0, 1.2), 1e-12, 100),
        _diagonal_solve)
    # the slip at α* is returned without a derivative (it would need the second derivative
    # of the pull in slip); cutting its inputs from the tangents keeps the golden-section loop
    # out of every derivative trace
    return alpha, _peak_slip(*jax.lax.stop_gradient((vehicle, soil, angles, alpha)), quadrature)


# ---------------------------------------------------------------------------------------------
# longitudinal drive

#: Default relaxation length σ [m] of the transient slip: about half the contact length of the
#: paper's wheel at 5 kN on the 20 % clay (r (sin θf − sin θr)/2 ≈ 0.4154 (0.50 + 0.22)/2),
#: the brush-model value σ = a (Pacejka 2012, §3.2): the shear displacement along the rim
#: (eq. 5) is renewed over one contact length of travel after a change of slip.
RELAXATION_LENGTH = 0.15
#: Default damping time τ_d [s] of the transient slip (Kelvin–Voigt: the force follows
#: κ' + τ_d dκ'/dt; zero in steady state). For the example vehicle (2400 kg, the paper's tire
#: on the 20 % clay: total slip stiffness C = 62.5 kN at the parked slip) the oscillation of
#: the vehicle mass on the slip "spring" at rest has ω_n = √(C/(m σ)) = 13 rad/s, so
#: ζ = τ_d ω_n/2 ≈ 0.66. Measured on the example's ramp (100 steps of 0.03 s): τ_d = 0 gives
#: 7 direction changes of the slip, 0.05–0.2 s give one (where the torque falls).
DAMPING_TIME = 0.1


@_pytree_dataclass
class SlipRelaxation:
    """Transient (relaxation-length) longitudinal slip, the standard low-speed treatment of
    vehicle-dynamics codes (Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. 2012, §7.2, the
    contact-point deflection model; Bernard & Clover 1995, SAE 950311, on the low-speed
    problem of eq. 2's slip).

    The wheel's slip is a state κ' that follows the slip velocity over a relaxation length σ:

        σ dκ'/dt + |v| κ' = rω − v,

    which relaxes to κ = (rω − v)/|v| in steady state and stays finite at v = 0 (where eq. 2
    jumps from s = 0 to s = 1). The soil sees the Bekker–Wong slip of the damped transient
    slip κ_d = κ' + τ_d dκ'/dt: s = κ_d/(1 + κ_d) when driving (κ_d ≥ 0, eq. 2's
    s = (rω − v)/(rω)) and s = κ_d when skidding (eq. 2's s = (rω − v)/v); the damping term is
    Pacejka's carcass damping in parallel with the deflection spring, which damps the
    oscillation of the vehicle mass on the slip "spring" at low speed (undamped there: the
    relaxation rate |v|/σ vanishes) and is zero in steady state, so steady-state results
    are eq. 2's.

    - `relaxation_length` σ [m] (default `RELAXATION_LENGTH`);
    - `damping_time` τ_d [s] (default `DAMPING_TIME`). With slip stiffness C [N] (total
      ∂Fx/∂s) and vehicle mass m the oscillation at rest has ω_n = √(C/(m σ)) and damping
      ratio ζ = τ_d ω_n/2.
    """

    relaxation_length: jax.Array = RELAXATION_LENGTH
    damping_time: jax.Array = DAMPING_TIME


def slip_of_transient(kappa):
    """Bekker–Wong slip s [-] (eq. 2) of a longitudinal slip κ = (rω − v)/|v| [-]:
    κ/(1 + κ) when driving (κ ≥ 0), κ when skidding; continuous with slope 1 at κ = 0."""
    kappa = jnp.asarray(kappa)
    drive = kappa >= 0
    return jnp.where(drive, kappa / (1.0 + jnp.maximum(kappa, 0.0)), kappa)


def transient_of_slip(slip):
    """Inverse of `slip_of_transient`: κ = s/(1 − s) when driving (s ∈ [0, 1)), s when
    skidding."""
    slip = jnp.asarray(slip)
    drive = slip >= 0
    return jnp.where(drive, slip / (1.0 - jnp.where(drive, slip, 0.0)), slip)


@_pytree_dataclass
class DriveState:
    """x [m], v [m/s] (vehicle), ω [rad/s] (all wheels), sinkage [m] (front, rear; NaN: not
    known yet, solved from eq. 13's start), transient_slip κ' [-] (see `SlipRelaxation`)."""

    x: jax.Array
    v: jax.Array
    omega: jax.Array
    sinkage: jax.Array
    transient_slip: jax.Array


def rolling(v, slip, radius, dtype=None) -> DriveState:
    """A vehicle rolling steadily at speed v [m/s] and slip s (eq. 2) at x = 0: ω from
    v = rω(1 − s), the transient slip at its steady value."""
    dtype = dtype or jnp.result_type(float)
    v, slip = jnp.asarray(v, dtype), jnp.asarray(slip, dtype)
    omega = jnp.where(slip >= 0, v / (radius * (1.0 - slip)), v * (1.0 + slip) / radius)
    return DriveState(x=jnp.zeros((), dtype), v=v, omega=omega,
                      sinkage=jnp.full((2,), jnp.nan, dtype),
                      transient_slip=transient_of_slip(slip))


def at_rest(vehicle: Vehicle, soil, angles, slope=0.0, *,
            quadrature: Quadrature = DEFAULT_QUADRATURE, dtype=None) -> DriveState:
    """The vehicle parked on the slope α [rad]: v = ω = 0 and the transient slip at which the
    four wheels' net drawbar pull carries the slope force (m g sin α; zero on flat ground).

    The rigid-wheel model already pulls at zero slip (its rim shear, eq. 3, acts at s = 0),
    so a vehicle started at κ' = 0 would creep forward under no torque until its slip
    deflection balanced that pull; the parked state starts from that balance. Searched on
    [MIN_SLIP, 0] (a soil that pulls nothing at s = 0 parks at κ' = 0); differentiable
    (implicit). On a slope steeper than the zero-slip pull carries, the parked slip is 0 and
    the vehicle rolls with the slope (no brakes are modelled).
    """
    dtype = dtype or jnp.result_type(float)
    z = jnp.zeros((), dtype)
    s, f_lo, f_hi, required = _slip_for_slope(vehicle, soil, angles, jnp.asarray(slope, dtype),
                                              jnp.full((), MIN_SLIP, dtype), z, quadrature)
    s = jnp.where(f_hi > required, s, 0.0)
    s = jnp.where(f_lo < required, s, jax.lax.stop_gradient(jnp.full_like(s, MIN_SLIP)))
    return DriveState(x=z, v=z, omega=z, sinkage=jnp.full((2,), jnp.nan, dtype),
                      transient_slip=transient_of_slip(s))


def torque_profile(knots, steps: int):
    """Piecewise-linear motor torque [N·m] at `steps` equal time steps through `knots`
    (values at equally spaced times from the start to the end of the drive)."""
    knots = jnp.asarray(knots)
    t = jnp.linspace(0.0, 1.0, steps)
    return jnp.interp(t, jnp.linspace(0.0, 1.0, knots.shape[0]), knots)


def _drive_step(vehicle, soil, angles, slope, dt, relaxation, quadrature, state: DriveState,
                torque):
    r = vehicle.wheel.radius
    inertia = 4.0 * vehicle.wheel_inertia
    sigma, tau = relaxation.relaxation_length, relaxation.damping_time
    speed = jnp.abs(state.v)
    # backward Euler for the transient slip, σ dκ'/dt + |v| κ' = rω − v (|v| from the step's
    # start): κ'⁺ is affine in ω⁺ and increases with it
    denom = 1.0 + dt * speed / sigma

    def transient_at(omega):
        kappa = (state.transient_slip + dt * (r * omega - state.v) / sigma) / denom
        rate = (r * omega - state.v - speed * kappa) / sigma
        slip = jnp.clip(slip_of_transient(kappa + tau * rate), MIN_SLIP, 1.0)
        return kappa, slip

    def axles_at(omega):
        kappa, s = transient_at(omega)
        return kappa, s, _axles(vehicle, soil, angles, slope, s, quadrature, guess=state.sinkage)

    def spin_residual(omega):
        # backward Euler for the wheel spin: I (ω⁺ − ω)/dt − τ + T_soil(s(ω⁺)); the soil
        # torque grows with slip and the slip with ω⁺, so the residual increases in ω⁺
        _, _, sol = axles_at(omega)
        return inertia * (omega - state.omega) / dt - torque + 2.0 * jnp.sum(sol.torque, -1)

    # ω_hi: the spin the motor torque alone would give against the largest resisting (skid)
    # torque; a bracketed scalar root in ω⁺ on [0, ω_hi], differentiated implicitly
    omega_hi = state.omega + dt * (jnp.abs(torque) + 4e3 * vehicle.wheel.radius
                                   * vehicle.mass * GRAVITY / 4.0) / inertia
    lo = jnp.zeros_like(state.omega)
    # the search evaluates the bracket's ends itself (one traced copy of the axle solves in
    # the step's root, not two) and returns them as aux (no derivative)
    omega, (f_lo, _) = jax.lax.custom_root(
        spin_residual, state.omega,
        lambda f, w0: _bracketed_root(f, lo, omega_hi, 1e-12 * (1.0 + omega_hi), 80,
                                      return_ends=True),
        _diagonal_solve, has_aux=True)
    f_lo = jax.lax.stop_gradient(f_lo)
    # the soil resists the spin but does not reverse it: if even ω⁺ = 0 leaves a positive
    # residual the wheel stands still, and ω⁺ = 0 does not move with the parameters (a bound,
    # not a root, so the implicit derivative does not apply there)
    stopped = f_lo >= 0
    omega = jnp.where(stopped, jax.lax.stop_gradient(lo), jnp.maximum(omega, 0.0))
    kappa, s, sol = axles_at(omega)
    pull = 2.0 * jnp.sum(sol.drawbar_pull, -1)
    resist = 2.0 * jnp.sum(sol.torque, -1)
    accel = (pull - vehicle.mass * GRAVITY * jnp.sin(slope)) / vehicle.mass
    # the soil resists motion but does not reverse it: no backward rolling
    v = jnp.maximum(state.v + dt * accel, 0.0)
    new = DriveState(x=state.x + dt * v, v=v, omega=omega, sinkage=sol.sinkage,
                     transient_slip=kappa)
    out = {"x": new.x, "v": v, "omega": omega, "slip": s, "sinkage": sol.sinkage,
           "drawbar_pull": pull, "torque_soil": resist, "converged": jnp.all(sol.converged)}
    return new, out


def simulate_drive(vehicle: Vehicle, soil, angles, torque, *, dt: float, slope=0.0,
                   state: DriveState | None = None, relaxation: SlipRelaxation | None = None,
                   checkpoint: bool = True, quadrature: Quadrature = DEFAULT_QUADRATURE):
    """Longitudinal drive in `lax.scan`: the vehicle's speed and position stepped explicitly
    (semi-implicit Euler), the stiff wheel spin and the transient slip (`SlipRelaxation`) by
    backward Euler (a scalar implicit solve per step). `torque` [N·m]: the total motor
    torque at the wheels at each step (its length sets the number of steps;
    `torque_profile` makes one from a few knots). Starts parked (`at_rest`) unless `state` is
    given (`rolling` gives a steady rolling start).

    Returns (final `DriveState`, trajectory dict of arrays per step: x, v, omega, slip (the
    Bekker–Wong slip the soil sees), sinkage (front, rear), drawbar_pull (total),
    torque_soil (total), converged). `checkpoint` rematerialises each step in reverse mode,
    so memory stays flat.
    """
    torque = jnp.asarray(torque)
    if state is None:
        state = at_rest(vehicle, soil, angles, slope, quadrature=quadrature,
                        dtype=torque.dtype)
    relaxation = SlipRelaxation() if relaxation is None else relaxation
    step = functools.partial(_drive_step, vehicle, soil, angles, slope, dt, relaxation,
                             quadrature)
    if checkpoint:
        step = jax.checkpoint(step)
    final, traj = jax.lax.scan(step, state, torque)
    return final, traj


__all__ = ["Vehicle", "axle_loads", "climb_slip", "max_climb_slope", "DriveState", "at_rest",
           "rolling", "SlipRelaxation", "slip_of_transient", "transient_of_slip",
           "torque_profile", "simulate_drive", "SlipResult", "GRAVITY", "RELAXATION_LENGTH",
           "DAMPING_TIME"]
