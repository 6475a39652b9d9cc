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

from ._kinematics import slip_ratio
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
    required = vehicle.mass * GRAVITY * jnp.sin(slope)

    def total(s):
        return _total_pull(vehicle, soil, angles, slope, s, quadrature)

    s_peak = jax.lax.stop_gradient(_peak_slip(vehicle, soil, angles, slope, quadrature))
    # from skid up to the peak: a gentle slope (or flat ground) needs a slightly negative slip,
    # since the rigid-wheel model already pulls at s = 0
    lo = jnp.full_like(s_peak, MIN_SLIP)
    s = jax.lax.custom_root(lambda s: total(s) - required, 0.5 * s_peak,
                            lambda f, s0: _bracketed_root(f, lo, s_peak, 1e-12, 100),
                            _diagonal_solve)
    sol = _axles(vehicle, soil, angles, slope, s, quadrature)
    front, rear = (jax.tree.map(lambda x, k=k: x[..., k], sol) for k in (0, 1))
    f_lo, f_peak = total(jnp.stack([lo, s_peak]))
    ok = (f_lo <= required) & (required <= f_peak) & jnp.all(sol.converged)
    return ClimbResult(slip=s, front=front, rear=rear, converged=ok)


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
    needs no derivative; the outer root is differentiated implicitly.
    """
    def excess(alpha):
        s_star = jax.lax.stop_gradient(_peak_slip(vehicle, soil, angles, alpha, quadrature))
        return (_total_pull(vehicle, soil, angles, alpha, s_star, quadrature)
                - vehicle.mass * GRAVITY * jnp.sin(alpha))

    # F decreases in α (loads fall as cos α, the required pull grows as sin α)
    alpha = jax.lax.custom_root(
        excess, jnp.asarray(0.3),
        lambda f, a0: _bracketed_root(lambda a: -f(a), jnp.zeros_like(a0),
                                      jnp.full_like(a0, 1.2), 1e-12, 100),
        _diagonal_solve)
    return alpha, _peak_slip(vehicle, soil, angles, alpha, quadrature)


# ---------------------------------------------------------------------------------------------
# longitudinal drive


@_pytree_dataclass
class DriveState:
    """x [m], v [m/s] (vehicle), ω [rad/s] (all wheels), sinkage [m] (front, rear)."""

    x: jax.Array
    v: jax.Array
    omega: jax.Array
    sinkage: jax.Array


def at_rest(dtype=None) -> DriveState:
    z = jnp.zeros((), dtype or jnp.result_type(float))
    return DriveState(x=z, v=z, omega=z, sinkage=jnp.full((2,), jnp.nan, z.dtype))


def torque_profile(knots, steps: int):
    """Piecewise-linear motor torque [N·m] at `steps` equal time steps through `knots`
    (values at equally spaced times from the start to the end of the drive)."""
    knots = jnp.asarray(knots)
    t = jnp.linspace(0.0, 1.0, steps)
    return jnp.interp(t, jnp.linspace(0.0, 1.0, knots.shape[0]), knots)


def _drive_step(vehicle, soil, angles, slope, dt, quadrature, state: DriveState, torque):
    r = vehicle.wheel.radius
    inertia = 4.0 * vehicle.wheel_inertia

    def axles_at(omega):
        s = jnp.clip(slip_ratio(omega, state.v, r), MIN_SLIP, 1.0)
        return s, _axles(vehicle, soil, angles, slope, s, quadrature, guess=state.sinkage)

    def spin_residual(omega):
        # backward Euler for the wheel spin: I (ω⁺ − ω)/dt − τ + T_soil(s(ω⁺, v)); T grows
        # with slip and slip with ω⁺, so the residual increases in ω⁺
        _, sol = axles_at(omega)
        return inertia * (omega - state.omega) / dt - torque + 2.0 * jnp.sum(sol.torque, -1)

    # The wheel spin is stiff at low speed (∂T/∂ω ≈ T'(s)(1 − s)/ω) and strongly nonlinear, so
    # it is stepped implicitly: a bracketed scalar root in ω⁺ on [0, ω_hi], differentiated
    # implicitly. ω_hi: the spin the motor torque alone would give against the largest
    # resisting (skid) torque.
    omega_hi = state.omega + dt * (jnp.abs(torque) + 4e3 * vehicle.wheel.radius
                                   * vehicle.mass * GRAVITY / 4.0) / inertia
    lo = jnp.zeros_like(state.omega)
    omega = jax.lax.custom_root(
        spin_residual, state.omega,
        lambda f, w0: _bracketed_root(f, lo, omega_hi, 1e-12 * (1.0 + omega_hi), 80),
        _diagonal_solve)
    # the soil resists the spin but does not reverse it: if even ω⁺ = 0 leaves a positive
    # residual the wheel stands still, and ω⁺ = 0 does not move with the parameters (a bound,
    # not a root, so the implicit derivative does not apply there)
    stopped = spin_residual(lo) >= 0
    # At v = 0 eq. 2 jumps from s = 0 (ω = 0) to s = 1 (ω > 0); a motor torque between the
    # soil torques at those two slips pins ω⁺ at 0⁺, the jump, which is no root either.
    pinned = stopped | ((state.v <= 0) & (omega <= 1e-9 * omega_hi))
    omega = jnp.where(pinned, jax.lax.stop_gradient(jnp.maximum(omega, 0.0)),
                      jnp.maximum(omega, 0.0))
    s, sol = axles_at(omega)
    pull = 2.0 * jnp.sum(sol.drawbar_pull, -1)
    resist = 2.0 * jnp.sum(sol.torque, -1)
    accel = (pull - vehicle.mass * GRAVITY * jnp.sin(slope)) / vehicle.mass
    # the soil resists motion but does not reverse it: no backward rolling
    v = jnp.maximum(state.v + dt * accel, 0.0)
    new = DriveState(x=state.x + dt * v, v=v, omega=omega, sinkage=sol.sinkage)
    out = {"x": new.x, "v": v, "omega": omega, "slip": s, "sinkage": sol.sinkage,
           "drawbar_pull": pull, "torque_soil": resist, "converged": jnp.all(sol.converged)}
    return new, out


def simulate_drive(vehicle: Vehicle, soil, angles, torque, *, dt: float, slope=0.0,
                   state: DriveState | None = None, checkpoint: bool = True,
                   quadrature: Quadrature = DEFAULT_QUADRATURE):
    """Longitudinal drive in `lax.scan`: the vehicle's speed and position stepped explicitly
    (semi-implicit Euler), the stiff wheel spin by backward Euler (a scalar implicit solve per
    step). `torque` [N·m]: the total motor torque at the wheels at each step (its length
    sets the number of steps; `torque_profile` makes one from a few knots). Starts from rest
    unless `state` is given.

    Returns (final `DriveState`, trajectory dict of arrays per step: x, v, omega, slip,
    sinkage (front, rear), drawbar_pull (total), torque_soil (total), converged).
    `checkpoint` rematerialises each step in reverse mode, so memory stays flat.
    """
    state = at_rest(jnp.asarray(torque).dtype) if state is None else state
    step = functools.partial(_drive_step, vehicle, soil, angles, slope, dt, quadrature)
    if checkpoint:
        step = jax.checkpoint(step)
    final, traj = jax.lax.scan(step, state, jnp.asarray(torque))
    return final, traj


__all__ = ["Vehicle", "axle_loads", "climb_slip", "max_climb_slope", "DriveState", "at_rest",
           "torque_profile", "simulate_drive", "SlipResult", "GRAVITY"]
