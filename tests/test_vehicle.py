"""diffterra as a vehicle-model library: warm starts, traction helpers, the quasi-static
four-wheel vehicle and the longitudinal drive, with gradients against finite differences."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffterra as dt
import diffterra.presets as P
from diffterra import vehicle as V

WHEEL, SOIL = P.PAPER_WHEEL, P.CLAY_W20
ANGLES = P.paper_angles("clay-w20", 5000.0)
CAR = V.Vehicle(mass=2400.0, wheelbase=3.2, cg_to_front=1.4, cg_height=0.8, wheel=WHEEL,
                wheel_inertia=2.0)


def central_fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


def soil_with(name, value):
    return dataclasses.replace(SOIL, **{name: value})


# ---------------------------------------------------------------------------------------------
# warm start


@pytest.mark.slow  # a speed feature (fewer iterations); the vehicle's answers stay fast
def test_warm_start_agrees_and_takes_fewer_iterations():
    loads = jnp.array([4000.0, 5000.0, 6500.0, 8000.0])
    slips = jnp.array([0.05, 0.2, 0.35, 0.6])
    cold = dt.solve(WHEEL, SOIL, ANGLES, loads, slips)
    # the previous step's sinkage at a nearby operating point, 0.1 % away: a drive step's
    # change (examples/vehicle.py's ramp at dt 0.03 s: median 1.3e-4, largest 7.7e-4,
    # measured). Since the solve interpolates from its third step a cold start converges in
    # three steps, and a guess 1 % off needs three as well (measured): no step saved there
    prev = dt.solve(WHEEL, SOIL, ANGLES, loads * 1.001, slips + 0.001)
    warm = dt.solve(WHEEL, SOIL, ANGLES, loads, slips, sinkage_guess=prev.sinkage)
    assert bool(jnp.all(warm.converged))
    np.testing.assert_allclose(warm.sinkage, cold.sinkage, rtol=1e-9)
    assert int(jnp.sum(warm.iterations)) < int(jnp.sum(cold.iterations))
    assert bool(jnp.all(warm.iterations <= cold.iterations))
    # a warm start does not change the derivatives (implicit differentiation)
    def z_of(kphi, guess):
        return dt.solve(WHEEL, soil_with("kphi", kphi), ANGLES, loads, slips,
                        sinkage_guess=guess).sinkage
    g_cold = jax.jacfwd(z_of)(SOIL.kphi, None)
    g_warm = jax.jacfwd(z_of)(SOIL.kphi, prev.sinkage)
    np.testing.assert_allclose(g_warm, g_cold, rtol=1e-8)


# ---------------------------------------------------------------------------------------------
# traction helpers


@pytest.mark.slow
def test_slip_for_drawbar_pull_inverts_the_model_and_its_gradient():
    target = jnp.array([300.0, 600.0, 750.0])
    res = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, target)
    assert bool(jnp.all(res.converged)) and bool(jnp.all(res.status == 0))
    np.testing.assert_allclose(dt.solve(WHEEL, SOIL, ANGLES, 5000.0, res.slip).drawbar_pull,
                               target, rtol=1e-9)
    for name, h in (("kphi", 1e-4 * SOIL.kphi), ("n", 1e-5), ("c", 1e-2)):
        f = lambda v, name=name: dt.slip_for_drawbar_pull(  # noqa: E731
            WHEEL, soil_with(name, v), ANGLES, 5000.0, target).slip
        g = jax.jacfwd(f)(getattr(SOIL, name))
        np.testing.assert_allclose(g, central_fd(f, getattr(SOIL, name), h), rtol=1e-5)
    # braking: a negative pull comes from skid
    brake = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, -400.0)
    assert bool(brake.converged) and float(brake.slip) < 0


def test_slip_for_drawbar_pull_hits_its_target_and_the_inverse_slope():
    """Default-suite form of the slip-for-pull tests: the slip found gives the target pull
    (forward model), and its derivative w.r.t. the target is 1/(∂Fx/∂s), the slope of the
    forward model by central differences in slip at that point."""
    target = jnp.array(600.0)

    def slip_of(f):
        return dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, f).slip

    res = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, target)
    assert bool(res.converged) and int(res.status) == 0
    s = float(res.slip)
    pull = lambda x: float(dt.solve(WHEEL, SOIL, ANGLES, 5000.0, x).drawbar_pull)  # noqa: E731
    assert pull(s) == pytest.approx(600.0, rel=1e-9)
    slope = central_fd(pull, s, 1e-5)
    assert float(jax.grad(slip_of)(target)) == pytest.approx(1.0 / slope, rel=1e-6)
    # a pull of twice the load cannot be had on this soil: `throw` (default) raises, naming
    # the status; throw=False returns the status and the slip at the searched range's end
    with pytest.raises(dt.SlipError, match="above the maximum drawbar pull"):
        dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, jnp.array(1e4))
    res = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, jnp.array(1e4), throw=False)
    assert not bool(res.converged) and res.status == dt.Status.PULL_ABOVE_MAXIMUM
    assert float(res.solution.drawbar_pull) < 1e4


@pytest.mark.slow
def test_unachievable_pull_is_flagged():
    peak = dt.max_drawbar_pull_slip(WHEEL, SOIL, ANGLES, 5000.0)
    res = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0,
                                   peak.solution.drawbar_pull + 10.0, throw=False)
    assert not bool(res.converged) and int(res.status) == dt.Status.PULL_ABOVE_MAXIMUM
    assert np.isfinite(float(res.slip))


@pytest.mark.slow
def test_max_drawbar_pull_slip_is_the_maximum_and_differentiable():
    res = dt.max_drawbar_pull_slip(WHEEL, SOIL, ANGLES, 5000.0)
    s = float(res.slip)
    assert 0.05 < s < 0.95 and not bool(res.at_bound)
    grid = jnp.linspace(s - 0.02, s + 0.02, 81)
    fx = dt.solve(WHEEL, SOIL, ANGLES, 5000.0, grid).drawbar_pull
    assert float(res.solution.drawbar_pull) >= float(jnp.max(fx)) - 1e-9
    for name, h in (("kphi", 1e-3 * SOIL.kphi), ("phi", 1e-4), ("K", 1e-5)):
        f = lambda v, name=name: dt.max_drawbar_pull_slip(  # noqa: E731
            WHEEL, soil_with(name, v), ANGLES, 5000.0).slip
        g = float(jax.jacfwd(f)(getattr(SOIL, name)))
        assert g == pytest.approx(float(central_fd(f, getattr(SOIL, name), h)), rel=1e-3)


@pytest.mark.slow
def test_best_efficiency_slip_against_a_dense_grid():
    res = dt.best_efficiency_slip(WHEEL, SOIL, ANGLES, 5000.0)
    grid = jnp.linspace(0.001, 0.999, 999)
    sol = dt.solve(WHEEL, SOIL, ANGLES, 5000.0, grid)
    eta = dt.tractive_efficiency(sol, grid, WHEEL.radius)
    k = int(jnp.argmax(eta))
    assert abs(float(res.slip) - float(grid[k])) <= 2e-3
    eta_star = dt.tractive_efficiency(res.solution, res.slip, WHEEL.radius)
    assert float(eta_star) >= float(eta[k]) - 1e-12 and 0 < float(eta_star) < 1


@pytest.mark.slow
def test_slip_for_drawbar_pull_value():
    target = jnp.array([300.0, 750.0])
    res = dt.slip_for_drawbar_pull(WHEEL, SOIL, ANGLES, 5000.0, target)
    assert bool(jnp.all(res.converged))
    np.testing.assert_allclose(dt.solve(WHEEL, SOIL, ANGLES, 5000.0, res.slip).drawbar_pull,
                               target, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# quasi-static vehicle


def test_axle_loads_balance_weight_and_moments():
    alpha = 0.2
    front, rear = V.axle_loads(CAR, alpha)
    m_g = CAR.mass * V.GRAVITY
    assert float(2 * (front + rear)) == pytest.approx(m_g * np.cos(alpha), rel=1e-12)
    # moments about the centre of gravity: the axles' normal loads against the traction that
    # carries the slope force, acting at the ground, h below the centre of gravity
    moment = (2 * rear * (CAR.wheelbase - CAR.cg_to_front) - 2 * front * CAR.cg_to_front
              - m_g * np.sin(alpha) * CAR.cg_height)
    assert abs(float(moment)) < 1e-9 * m_g


@pytest.mark.parametrize("alpha", [0.0, 0.1])
def test_climb_slip_balances_the_slope(alpha):
    res = V.climb_slip(CAR, SOIL, ANGLES, alpha)
    assert bool(res.converged)
    pull = 2 * (res.front.drawbar_pull + res.rear.drawbar_pull)
    m_g = CAR.mass * V.GRAVITY
    assert float(pull) == pytest.approx(m_g * np.sin(alpha), rel=1e-9, abs=1e-9 * m_g)
    if alpha == 0:  # the rigid-wheel model already pulls at s = 0: flat ground needs skid
        assert float(res.slip) < 0
    # a slope steeper than the maximum is flagged
    assert not bool(V.climb_slip(CAR, SOIL, ANGLES, 0.6).converged)


@pytest.mark.slow
def test_max_climb_slope_and_its_soil_sensitivities():
    alpha, s = V.max_climb_slope(CAR, SOIL, ANGLES)
    alpha = float(alpha)
    assert 0.05 < alpha < 0.6
    # at α*, the best total pull over a dense slip grid just carries the slope
    grid = jnp.linspace(0.0, 1.0, 2001)
    front, rear = V.axle_loads(CAR, alpha)
    pull = 2 * (dt.solve(WHEEL, SOIL, ANGLES, front, grid).drawbar_pull
                + dt.solve(WHEEL, SOIL, ANGLES, rear, grid).drawbar_pull)
    assert float(jnp.max(pull)) == pytest.approx(CAR.mass * V.GRAVITY * np.sin(alpha),
                                                 rel=1e-5)
    for name, h in (("kc", 1e-3 * 1e5), ("kphi", 1e-4 * SOIL.kphi), ("n", 1e-5),
                    ("c", 1e-1), ("phi", 1e-5)):
        f = lambda v, name=name: V.max_climb_slope(CAR, soil_with(name, v), ANGLES)[0]  # noqa: E731
        g = float(jax.grad(f)(getattr(SOIL, name)))
        assert g == pytest.approx(float(central_fd(f, getattr(SOIL, name), h)), rel=2e-4), name


# ---------------------------------------------------------------------------------------------
# drive


STEPS, DT = 90, 0.02


# a moving start (1 m/s at slip 0.1, transient slip at its steady value)
MOVING = V.rolling(1.0, 0.1, WHEEL.radius)


def _distance(knots, kphi=SOIL.kphi, c=SOIL.c, state=MOVING):
    soil = dataclasses.replace(SOIL, kphi=kphi, c=c)
    return V.simulate_drive(CAR, soil, ANGLES, V.torque_profile(knots, STEPS), dt=DT,
                            state=state)[0].x


# compiled once for all drive tests (same shapes)
distance = jax.jit(_distance)
distance_grad = jax.jit(jax.grad(_distance, argnums=(0, 1, 2)))
trajectory = jax.jit(lambda knots: V.simulate_drive(CAR, SOIL, ANGLES,
                                                    V.torque_profile(knots, STEPS), dt=DT))


def test_transient_slip_maps_to_eq2_slip():
    """slip_of_transient((rω − v)/v) is eq. 2's slip, driving and skidding, and the two maps
    are inverse."""
    r = WHEEL.radius
    v = jnp.array([1.0, 1.0, 1.0, 2.0, 0.5])
    omega = jnp.array([1.0 / r, 1.25 / r, 4.0 / r, 1.0 / r, 0.1 / r])  # s = 0, 0.2, 0.75, skid
    kappa = (r * omega - v) / v
    np.testing.assert_allclose(V.slip_of_transient(kappa), dt.slip_ratio(omega, v, r),
                               rtol=1e-14, atol=1e-15)
    s = jnp.array([-0.9, -0.3, 0.0, 0.1, 0.6, 0.97])
    np.testing.assert_allclose(V.slip_of_transient(V.transient_of_slip(s)), s, rtol=1e-14)
    # continuous with slope 1 through κ = 0 (no kink in the slip the soil sees)
    g = jax.vmap(jax.grad(V.slip_of_transient))(jnp.array([-1e-9, 0.0, 1e-9]))
    np.testing.assert_allclose(g, 1.0, rtol=1e-8)


def _flips(series, tol=1e-9):
    """Sign changes of the step-to-step change of a series (changes below `tol` ignored)."""
    d = np.diff(np.asarray(series))
    d = d[np.abs(d) > tol]
    return int(np.sum(np.sign(d[1:]) != np.sign(d[:-1])))


RAMP = jnp.array([0.0, 1500.0, 2500.0, 2500.0, 1500.0, 0.0])  # examples/vehicle.py's ramp
REST_STEPS, REST_DT = 100, 0.03


@jax.jit
def _from_rest(knots):
    """Trajectory from the parked state under the ramp, and d(distance)/d(knots) (forward
    mode), in one compilation."""
    rest = V.at_rest(CAR, SOIL, ANGLES)

    def run(k):
        final, traj = V.simulate_drive(CAR, SOIL, ANGLES, V.torque_profile(k, REST_STEPS),
                                       dt=REST_DT, state=rest)
        return final.x, traj

    g, traj = jax.jacfwd(run, has_aux=True)(knots)
    return traj, g


def test_drive_from_rest_has_no_stick_slip_chatter_and_exact_gradients():
    """From rest under the example's torque ramp: slip, speed and sinkage change direction
    at most once each (when the torque falls), the speed never drops while the torque rises,
    and the distance gradient w.r.t. the knots matches central differences. Before the
    transient slip (eq. 2's slip at v → 0) the slip flipped between 0 and −0.06 every step
    for the first 0.7 s (measured on this ramp: 24 flips in slip, 22 in speed, 13 speed drops
    while the torque rose)."""
    traj, g = _from_rest(RAMP)
    assert bool(jnp.all(traj["converged"]))
    torque = np.asarray(V.torque_profile(RAMP, REST_STEPS))
    v, slip, z = (np.asarray(traj[k]) for k in ("v", "slip", "sinkage"))
    assert _flips(v) <= 1 and _flips(slip) <= 1 and _flips(z[:, 0]) <= 1 and _flips(z[:, 1]) <= 1
    rising = np.diff(torque) > 0
    assert np.all(np.diff(v)[rising] >= -1e-12)
    assert v.max() > 0.3 and float(traj["x"][-1]) > 0.5  # it did drive off
    # parked: the first step's slip carries no net pull (the rigid wheel pulls at s = 0)
    assert slip[0] < 0 and abs(float(traj["drawbar_pull"][0])) < 1e-6 * CAR.mass * V.GRAVITY
    for i in range(1, 6):
        e = jnp.zeros(6).at[i].set(1.0)
        fd = (float(_from_rest(RAMP + e)[0]["x"][-1])
              - float(_from_rest(RAMP - e)[0]["x"][-1])) / 2.0
        assert float(g[i]) == pytest.approx(fd, rel=1e-5), i
    assert float(g[0]) == 0.0  # the first knot is at t = 0, where the wheel is parked


def test_transient_slip_relaxes_to_the_steady_climb_slip():
    """Rolling up a slope from a wrong slip under the constant climbing torque, the transient
    slip relaxes to climb_slip's steady slip, and so does eq. 2's slip of the wheel's ω and
    v: steady-state results are the model's."""
    alpha = 0.1
    climb = V.climb_slip(CAR, SOIL, ANGLES, alpha)
    tau = 2.0 * float(climb.front.torque + climb.rear.torque)
    start = V.rolling(1.0, -0.1, WHEEL.radius)  # skidding
    final, traj = jax.jit(lambda t: V.simulate_drive(CAR, SOIL, ANGLES, t, dt=DT, slope=alpha,
                                                     state=start))(jnp.full(150, tau))
    s_star = float(climb.slip)
    assert float(traj["slip"][0]) < s_star - 0.01  # it starts away from the steady slip
    assert float(traj["slip"][-1]) == pytest.approx(s_star, abs=1e-6)
    eq2 = float(dt.slip_ratio(final.omega, final.v, WHEEL.radius))
    assert eq2 == pytest.approx(s_star, abs=1e-6)
    m_g = CAR.mass * V.GRAVITY
    assert float(traj["drawbar_pull"][-1]) == pytest.approx(m_g * np.sin(alpha), rel=1e-5)


@pytest.mark.slow  # its own compile (~1 min)
def test_drive_from_rest_through_slip_zero_and_spin_is_finite():
    # ramp up, cut (the wheels skid, slip < 0, while coasting), then far too much torque
    knots = jnp.array([0.0, 2500.0, 0.0, 0.0, 2e4, 2e4])
    final, traj = trajectory(knots)
    for k, v in traj.items():
        assert bool(jnp.all(jnp.isfinite(v))), k
    slip = np.asarray(traj["slip"])
    assert slip[0] < 0  # parked at the slip of zero net pull
    assert slip.min() < slip[0] < 0 < slip.max() and slip.max() > 0.9
    assert bool(jnp.all(traj["converged"]))
    rest = V.at_rest(CAR, SOIL, ANGLES)
    grads = distance_grad(knots, SOIL.kphi, SOIL.c, rest)
    assert all(bool(jnp.all(jnp.isfinite(g))) for g in grads)


@pytest.mark.slow  # ~100 s of compilation: the default suite keeps the warm-start, axle-load
#                    and climb tests for this part (the quick calibration needs the room)
def test_drive_gradients_against_finite_differences():
    """From a moving start, where no clamp (ω ≥ 0, v ≥ 0) switches within the
    finite-difference steps."""
    knots = jnp.array([2000.0, 2500.0, 2200.0, 2200.0, 1500.0, 800.0])
    g_knots, g_kphi, g_c = distance_grad(knots, SOIL.kphi, SOIL.c)
    for i in range(6):
        e = jnp.zeros(6).at[i].set(1.0)
        fd = (distance(knots + e) - distance(knots - e)) / 2.0
        assert float(g_knots[i]) == pytest.approx(float(fd), rel=1e-4, abs=1e-9), i
    h = 1e-5 * SOIL.kphi
    fd_kphi = (distance(knots, SOIL.kphi + h) - distance(knots, SOIL.kphi - h)) / (2 * h)
    fd_c = (distance(knots, SOIL.kphi, SOIL.c + 1.0)
            - distance(knots, SOIL.kphi, SOIL.c - 1.0)) / 2.0
    assert float(g_kphi) == pytest.approx(float(fd_kphi), rel=1e-4)
    assert float(g_c) == pytest.approx(float(fd_c), rel=1e-4)
