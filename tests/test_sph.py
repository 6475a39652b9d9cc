"""SPH clay solver: kernel, constitutive return, neighbour list, geostatic column, failure
reporting, forward-mode derivatives (fast); column collapse, plate and wheel (slow)."""

import dataclasses
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffterra as dt
import diffterra.presets as P
from diffterra import sph
from diffterra.soil import plane_strain_drucker_prager
from diffterra.sph import _solver

CLAY = sph.SPH_SOILS["clay-w20"]


def test_wendland_kernel_normalised_and_gradient_consistent():
    h = 0.013
    r = np.linspace(0.0, 2 * h, 20001)
    w = np.asarray(_solver.kernel_value(jnp.asarray(r), h))
    integral = np.trapezoid(w * 2 * np.pi * r, r)
    assert abs(integral - 1.0) < 1e-6
    # ∇W = F·x_ij: F·r must be dW/dr (central differences)
    rr = np.array([0.1, 0.5, 1.0, 1.5, 1.9]) * h
    _, f = _solver._kernel(jnp.asarray(rr * rr), h)
    eps = 1e-7 * h
    dwdr = (np.asarray(_solver.kernel_value(jnp.asarray(rr + eps), h))
            - np.asarray(_solver.kernel_value(jnp.asarray(rr - eps), h))) / (2 * eps)
    np.testing.assert_allclose(np.asarray(f) * rr, dwdr, rtol=1e-6)


def _yield(sig, alpha, k):
    sxx, szz, sxz, syy = sig.T
    i1 = sxx + szz + syy
    p = i1 / 3
    j2 = 0.5 * ((sxx - p) ** 2 + (szz - p) ** 2 + (syy - p) ** 2) + sxz**2
    return alpha * i1 + np.sqrt(j2) - k, i1


def test_return_map_on_cone_inside_unchanged_and_idempotent():
    dp = plane_strain_drucker_prager(CLAY.c, CLAY.phi)
    alpha, k = float(dp.alpha_phi), float(dp.k_c)
    rng = np.random.default_rng(0)
    sig = rng.normal(scale=30e3, size=(2000, 4)) - 20e3
    out = np.asarray(sph.return_map(jnp.asarray(sig), alpha, k))
    f_out, i1_out = _yield(out, alpha, k)
    assert f_out.max() < 1e-9 * k + 1e-6
    assert i1_out.max() <= k / alpha * (1 + 1e-12)            # tension cut at the apex
    f_in, _ = _yield(sig, alpha, k)
    inside = f_in < 0
    np.testing.assert_allclose(out[inside], sig[inside], rtol=0, atol=1e-9)
    again = np.asarray(sph.return_map(jnp.asarray(out), alpha, k))
    np.testing.assert_allclose(again, out, rtol=1e-12, atol=1e-6)
    # plastic points land on the cone (or the apex), with an unchanged mean stress when the
    # trial point is below the apex (stress scaling keeps I1)
    below = (~inside) & (sig[:, :2].sum(1) + sig[:, 3] < k / alpha)
    np.testing.assert_allclose(f_out[below], 0.0, atol=1e-6 * k)
    np.testing.assert_allclose(_yield(out[below], alpha, k)[1],
                               _yield(sig[below], alpha, k)[1], rtol=1e-12)


def test_return_map_derivatives_finite_at_isotropic_stress():
    dp = plane_strain_drucker_prager(CLAY.c, CLAY.phi)
    iso = jnp.array([-1e4, -1e4, 0.0, -1e4])
    jac = jax.jacfwd(lambda s: sph.return_map(s, dp.alpha_phi, dp.k_c))(iso)
    assert np.all(np.isfinite(np.asarray(jac)))
    g = jax.grad(lambda c: sph.return_map(jnp.array([5e4, 0.0, 0.0, 0.0]),
                                          *plane_strain_drucker_prager(c, CLAY.phi).__dict__
                                          .values()).sum())(CLAY.c)
    assert np.isfinite(float(g))


def test_compaction_cap_identity_inside_and_log_linear_hardening():
    """Inside the cap: unchanged. Isotropic compression in small increments through the cap:
    the pressure follows p = p_c0 exp(εv_p / λ*) with εv_p = ε − (p − p_c0)/K (explicit
    hardening: error O(increment)), and the deviator is never touched."""
    bulk, lam, pc0 = 5e6, 0.05, 20e3
    sig = jnp.array([-5e3, -8e3, 1e3, -6e3])
    out, pc = _solver.cap_return(sig, jnp.asarray(pc0), bulk, lam)
    np.testing.assert_array_equal(np.asarray(out), np.asarray(sig))
    assert float(pc) == pc0
    dev = jnp.array([2e3, -1e3, 1.5e3, -1e3])           # traceless (xx, zz, xz, yy)
    s, pc, eps = -pc0 * jnp.array([1.0, 1.0, 0.0, 1.0]) + dev, jnp.asarray(pc0), 0.0
    d_eps = 2e-5
    for _ in range(3000):
        s = s - bulk * d_eps * jnp.array([1.0, 1.0, 0.0, 1.0])   # ΔI1/3 = −K Δεv
        eps += d_eps
        s, pc = _solver.cap_return(s, pc, bulk, lam)
    p = -float(s[0] + s[1] + s[3]) / 3
    dev_out = np.asarray(s) - np.array([-p, -p, 0.0, -p])
    np.testing.assert_allclose(dev_out, np.asarray(dev), atol=1e-6)
    eps_p = eps - (p - pc0) / bulk
    assert p == pytest.approx(pc0 * np.exp(eps_p / lam), rel=1e-2)
    assert p > 2 * pc0                                   # it hardened


def test_neighbour_list_matches_brute_force_and_flags_overflow():
    sc = sph.geostatic_bin(CLAY, width=0.12, depth=0.08, spacing=0.01)
    cfg = sc.cfg
    rng = np.random.default_rng(1)
    x = np.asarray(sc.state.x) + rng.uniform(-0.3, 0.3, size=sc.state.x.shape) * cfg.spacing
    nbr, overflow = sph.build_neighbours(jnp.asarray(x), cfg)
    nbr = np.asarray(nbr)
    assert not bool(overflow)
    d2 = ((x[:, None] - x[None]) ** 2).sum(-1)
    for i in range(len(x)):
        truth = set(np.flatnonzero((d2[i] <= cfg.cutoff**2) & (np.arange(len(x)) != i)))
        got = set(nbr[i][nbr[i] < len(x)])
        assert got == truth
        # compacted: the neighbours first, each once, then the ghost index only
        assert (nbr[i][: len(truth)] < len(x)).all() and (nbr[i][len(truth):] == len(x)).all()
    import dataclasses

    small = dataclasses.replace(cfg, capacity=8)
    assert bool(sph.build_neighbours(jnp.asarray(x), small)[1])


def test_geostatic_column_at_rest():
    """Vertical stress = ρ g depth within 3 % away from the walls after 0.05 s, no drift."""
    sc = sph.geostatic_bin(CLAY, width=0.2, depth=0.15, spacing=0.01)
    state, _ = sph.run(sc, 0.05, frames=2)
    ns = sc.cfg.n_soil
    x = np.asarray(state.x[:ns])
    s = np.asarray(state.sigma[:ns])
    depth = 0.15 - x[:, 1]
    away = (x[:, 0] > 0.04) & (x[:, 0] < 0.16) & (depth > 0.03) & (x[:, 1] > 0.03)
    ratio = -s[away, 1] / (float(CLAY.density) * 9.81 * depth[away])
    assert np.all(np.abs(ratio - 1.0) < 0.03), (ratio.min(), ratio.max())
    drift = np.abs(x - np.asarray(sc.state.x[:ns])).max()
    assert drift < 0.01 * sc.cfg.spacing
    assert np.abs(np.asarray(state.v[:ns])).max() < 5e-3


def test_blow_up_is_reported_with_step_and_cause():
    import dataclasses

    sc = sph.geostatic_bin(CLAY, width=0.1, depth=0.08, spacing=0.01)
    bad = dataclasses.replace(sc, cfg=dataclasses.replace(sc.cfg, dt=40 * sc.cfg.dt))
    with pytest.raises(sph.SPHError, match=r"between steps \d+ and \d+.*(non-finite|runaway|"
                                           r"left the domain|half the skin)") as err:
        sph.run(bad, 400 * bad.cfg.dt, frames=40)
    assert err.value.flags and set(err.value.statuses) <= {
        dt.Status.NON_FINITE, dt.Status.RUNAWAY_VELOCITY, dt.Status.LEFT_DOMAIN,
        dt.Status.SKIN_EXCEEDED} and len(err.value.statuses) == bin(err.value.flags).count("1")
    # throw=False: the run stops after the failing frame and returns the frames so far
    state, series = sph.run(bad, 400 * bad.cfg.dt, frames=40, throw=False)
    step = int(err.value.args[0].split("between steps ")[1].split()[2])  # the failing frame's end
    assert int(state.flags) == err.value.flags and int(state.steps) == step
    assert len(series["t"]) == step // (400 // 40) < 40


def _plate_force(soil, steps=200):
    sc = sph.plate_test(CLAY, plate_width=0.06, rate=0.5, max_sinkage=0.02, spacing=0.01,
                        bin_width=0.24, depth=0.12, settle=0.0)
    state = sph.advance(sc.state, soil, sc.cfg, steps)
    return state.body.force[1]


def test_forward_derivatives_match_finite_differences():
    """jvp of the plate reaction after 200 steps (7 mm in) w.r.t. c, φ, E vs central FD."""
    base = CLAY
    for name, rel in (("c", 1e-3), ("phi", 1e-3), ("E", 1e-3)):
        x0 = float(getattr(base, name))

        def f(value, name=name):
            return _plate_force(base.replace(**{name: value}))

        value, tangent = jax.jvp(f, (jnp.asarray(x0),), (jnp.asarray(1.0),))
        h = rel * x0
        fd = (f(x0 + h) - f(x0 - h)) / (2 * h)
        assert np.isfinite(float(tangent))
        scale = abs(float(fd)) + 1e-3 * abs(float(value)) / x0
        assert abs(float(tangent) - float(fd)) <= 0.02 * scale, (name, float(tangent), float(fd))


def _particle_on_wheel(theta_deg, stick_predictor, dt=1e-4):
    """One soil particle resting on a fixed, non-rotating wheel (r 0.2 m) at θ from its top,
    at the penalty contact's equilibrium penetration; returns (state, soil, cfg, tangent)."""
    from diffterra.sph._scenes import _no_body

    dx, radius, theta = 0.01, 0.2, math.radians(theta_deg)
    soil = sph.SPHSoil(E=1e6, poisson=0.3, density=1850.0, c=0.0, phi=math.radians(30.0))
    cfg = _solver.Config(spacing=dx, dt=dt, n_soil=1, n_wall=0, domain=(-0.5, 0.5, -0.5, 0.5),
                         capacity=4, cell_capacity=4, body=sph.RigidWheel(radius),
                         friction=0.4, stick_predictor=stick_predictor)
    mass = 1850.0 * dx * dx
    pen = mass * 9.81 * math.cos(theta) / 1e6
    r = radius + 0.5 * dx - pen
    x = jnp.array([[r * math.sin(theta), r * math.cos(theta)]])
    body = dataclasses.replace(_no_body(jnp.float64), mass=jnp.asarray(1e12),
                               t_start=jnp.asarray(1e9), t_ramp=jnp.asarray(1.0))
    state = _solver.State(x=x, v=jnp.zeros_like(x), sigma=jnp.zeros((1, 4)),
                          rho=jnp.full((1,), 1850.0), nbr=jnp.ones((1, 4), jnp.int32), x_ref=x,
                          t=jnp.asarray(0.0), steps=jnp.asarray(0, jnp.int32),
                          flags=jnp.asarray(0, jnp.int32), body=body)
    return state, soil, cfg, np.array([math.cos(theta), -math.sin(theta)])


def test_contact_friction_sticks_below_and_slides_at_coulomb_rate_above_the_friction_angle():
    """A particle on a fixed wheel (friction 0.4, i.e. 21.8°) at 10° from the top sticks: with
    the predictor cap it does not move along the rim (≤ 1e-9 m in 0.05 s), while the plain cap
    lets it creep by about g sin θ dt per step (≥ 1e-6 m); at 35° it slides by ½ g (sin θ −
    0.4 cos θ) t² within 3 % (Coulomb), with either cap."""
    t_end = 0.05
    for predictor in (True, False):
        state, soil, cfg, tangent = _particle_on_wheel(10.0, predictor)
        end = _solver.advance(state, soil, cfg, int(round(t_end / cfg.dt)))
        creep = abs(float(np.dot(np.asarray(end.x[0] - state.x[0]), tangent)))
        assert int(end.flags) == 0
        assert creep <= 1e-9 if predictor else creep >= 1e-6
        state, soil, cfg, tangent = _particle_on_wheel(35.0, predictor)
        end = _solver.advance(state, soil, cfg, int(round(t_end / cfg.dt)))
        slid = float(np.dot(np.asarray(end.x[0] - state.x[0]), tangent))
        th = math.radians(35.0)
        expected = 0.5 * 9.81 * (math.sin(th) - 0.4 * math.cos(th)) * t_end**2
        assert abs(slid - expected) <= 0.03 * expected


def test_steady_window_is_stated_per_travel_not_per_frame():
    """The steady rule does not depend on how often frames are written: sinkage relaxing as
    z = z∞ + A exp(−x/L) becomes steady where |dz/dx| = slope, i.e. at
    x* = L ln(A / (L slope)); sampled at 20 and at 5 mm of travel per frame, the window opens
    within one coarse frame of x* for both. A steady drift at 1.5 × slope never is steady,
    and nothing before the drive starts counts."""
    slope = sph.steady_window.__kwdefaults__["slope"]
    z_inf, amp, length = 0.05, 0.02, 0.15
    x_star = length * np.log(amp / (length * slope))
    for step in (0.02, 0.005):
        x = np.arange(0.0, 1.2, step)
        t = x / 0.5
        z = z_inf + amp * np.exp(-x / length)
        i0, steady = sph.steady_window(z, x, t, 0.0)
        assert steady
        assert abs(x[i0] - x_star) <= 0.02 + 1e-9, (step, x[i0], x_star)
        drift = z_inf - 1.5 * slope * x
        assert not sph.steady_window(drift, x, t, 0.0)[1]
        # flat before the drive (t < t_from) does not open the window
        assert sph.steady_window(np.full_like(x, z_inf), x, t, t[-2])[1] is False


def test_savgol_edges_are_not_noisier_than_the_interior():
    """The steady rule reads the change of the smoothed sinkage between the *last* frames, so
    the smoother's ends must not be noisier than its middle. On white noise (4000 series of 80
    samples), the standard deviation of the last and first change is within 1.5× an interior
    one for the default edge handling at 7 and 15 samples (the shrinking one-sided window
    gives 2.2× and 2.8×: it fails the same bound); the default agrees with
    scipy.signal.savgol_filter(mode="interp") and keeps a quadratic exactly, also on series
    shorter than one window. The smoother is linear, so it is applied to the noise as its
    matrix (its response to each unit series, checked against a direct call)."""
    from scipy.signal import savgol_filter

    rng = np.random.default_rng(0)
    noise = rng.standard_normal((4000, 80))
    for window in (7, 15):
        for edge, ok in (("interp", True), ("shrink", False)):
            matrix = np.array([sph.savgol(e, window, edge=edge) for e in np.eye(80)]).T
            assert np.allclose(matrix @ noise[1], sph.savgol(noise[1], window, edge=edge),
                               rtol=0, atol=1e-12)
            change = np.diff(noise @ matrix.T, axis=1)
            sd = change.std(axis=0)
            interior = sd[30:50].mean()
            quiet_ends = bool(max(sd[0], sd[-1]) <= 1.5 * interior)
            assert quiet_ends == ok, (window, edge, sd[-1] / interior)
        y = noise[0]
        assert np.allclose(sph.savgol(y, window), savgol_filter(y, window, 2, mode="interp"),
                           rtol=0, atol=1e-12)
    x = np.arange(30.0)
    quad = 1.0 + 0.3 * x - 0.01 * x**2
    for edge in ("interp", "shrink"):
        assert np.allclose(sph.savgol(quad, 15, edge=edge), quad, rtol=0, atol=1e-12)
        assert np.allclose(sph.savgol(quad[:9], 15, edge=edge), quad[:9], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="edge"):
        sph.savgol(quad, 7, edge="mirror")


def test_wheel_ramp_is_a_run_parameter_keyed_only_off_its_default():
    """`wheel_run(ramp=...)`: the ω ramp reaches the scene (its duration and the start of the
    steady search grow with it) and the run-cache key, but the default ramp (None or the
    scene's own 0.15 s) leaves the key as it was before ramp was a parameter, so cached runs
    stay valid; a non-positive ramp is refused."""
    from diffterra.sph import _runs, _scenes

    name, sp = _runs._soil_of("clay-w20")
    args = (name, sp, 5000.0, 0.2, 0.02, 0.5, 0.8, 0.4, 0.2, 0.4154, 0.285, 80, 32, False)
    default = _runs._wheel_params(*args)
    assert "ramp" not in default
    assert _runs._wheel_params(*args, _scenes.WHEEL_RAMP_S) == default
    slow = _runs._wheel_params(*args, 0.5)
    assert slow["ramp"] == 0.5 and {k: v for k, v in slow.items() if k != "ramp"} == default
    assert _runs._cache_path("/c", "wheel", slow) != _runs._cache_path("/c", "wheel", default)
    base, ramped = _runs._wheel_scene(sp, default), _runs._wheel_scene(sp, slow)
    assert base.meta["ramp"] == _scenes.WHEEL_RAMP_S and ramped.meta["ramp"] == 0.5
    assert math.isclose(ramped.meta["duration"] - base.meta["duration"],
                        0.5 - _scenes.WHEEL_RAMP_S, rel_tol=1e-12)
    assert float(ramped.state.body.t_ramp) == 0.5
    with pytest.raises(ValueError, match="ramp must be positive"):
        sph.wheel_run("clay-w20", ramp=0.0)


def test_wheel_h_ratio_is_a_run_parameter_keyed_only_off_its_default():
    """`wheel_run(h_ratio=...)`: the smoothing length reaches the scene's configuration (h,
    the neighbour capacity, the cutoff) and the cache key, the time step stays the default
    h's, and the default keeps the key it had before h_ratio was a parameter; a ratio outside
    [1, 2] is refused."""
    from diffterra.sph import _runs

    name, sp = _runs._soil_of("clay-w20")
    args = (name, sp, 5000.0, 0.2, 0.04, 0.5, 0.2, 0.4, 0.2, 0.4154, 0.285, 10, 2, False)
    default = _runs._wheel_params(*args)
    assert "h_ratio" not in default
    narrow = _runs._wheel_params(*args, None, 2, None, None, 1.0, 1.2)
    assert narrow["h_ratio"] == 1.2
    assert {k: v for k, v in narrow.items() if k != "h_ratio"} == default
    assert _runs._cache_path("/c", "wheel", narrow) != _runs._cache_path("/c", "wheel", default)
    base, small = _runs._wheel_scene(sp, default), _runs._wheel_scene(sp, narrow)
    assert base.cfg.h_ratio == 1.3 and small.cfg.h_ratio == 1.2
    assert small.cfg.h == pytest.approx(1.2 * 0.04) and small.cfg.capacity < base.cfg.capacity
    assert small.cfg.dt == base.cfg.dt
    with pytest.raises(ValueError, match="h_ratio"):
        sph.wheel_run("clay-w20", h_ratio=0.9)


def test_wheel_bin_ahead_is_a_run_parameter_keyed_only_off_the_old_bin():
    """`wheel_run(ahead=...)`: the soil ahead of the wheel's last position [m] sets the bin's
    length in 2D and 3D (start r + 0.1 m, the travel, speed × ramp for the ramp, then
    `ahead`; 3D rounded to whole rows); the default is `WHEEL_BIN_AHEAD_RADII[dim]` radii
    (2.5 in 2D, 1.5 in 3D); an `ahead` of 2.5 radii (the bin of the runs made before it was
    a parameter) stays out of the cache key, any other enters it, the 3D default included,
    so that a cached 3D run of the longer bin is not taken for the default; an `ahead` that
    would put the rim into the end wall is refused."""
    from diffterra.sph import _runs, _scenes

    assert sph.WHEEL_BIN_AHEAD_RADII == {2: 2.5, 3: 1.5}
    name, sp = _runs._soil_of("clay-w20")
    r, travel, speed, dx = 0.4154, 0.3, 0.5, 0.04
    for dim in (2, 3):
        args = (name, sp, 5000.0, 0.2, dx, speed, travel, 0.2, 0.2, r, 0.285, 10, 2, False,
                None, dim)
        default = _runs._wheel_params(*args)
        old = _runs._wheel_params(*args, ahead=2.5 * r)
        assert "ahead" not in old
        assert _runs._wheel_params(*args, ahead=sph.WHEEL_BIN_AHEAD_RADII[dim] * r) == default
        if dim == 2:
            assert default == old
        else:
            assert default["ahead"] == pytest.approx(1.5 * r)
            assert {k: v for k, v in default.items() if k != "ahead"} == old
        short = _runs._wheel_params(*args, ahead=0.6)
        assert short["ahead"] == 0.6 and {k: v for k, v in short.items()
                                         if k != "ahead"} == old
        keys = {_runs._cache_path("/c", "wheel", p) for p in (default, old, short)}
        assert len(keys) == (2 if dim == 2 else 3)
        for params, ahead in ((old, 2.5 * r), (short, 0.6),
                              (default, sph.WHEEL_BIN_AHEAD_RADII[dim] * r)):
            scene = _runs._wheel_scene(sp, params)
            soil_x = np.asarray(scene.state.x[:scene.cfg.n_soil, 0])
            length = (r + 0.1) + travel + speed * 0.15 + ahead
            assert abs(soil_x.max() + 0.5 * dx - length) <= 0.5 * dx + 1e-9, (dim, ahead)
            assert float(scene.state.body.centre[0]) == pytest.approx(r + 0.1)
    with pytest.raises(ValueError, match="ahead must exceed the wheel radius"):
        sph.wheel_run("clay-w20", ahead=0.4)
    with pytest.raises(ValueError, match="ahead must exceed the wheel radius"):
        _scenes.wheel_test(sp, ahead=0.3)


def test_scenes_fill_their_bins_to_the_stated_surface():
    """The soil lattice's top (last row + dx/2) is the surface the sinkage, the geostatic stress
    and the plate and column heights are measured from, also where the bin is not a whole
    number of rows (a 0.4 m bin at dx 28 mm held 14 rows = 0.392 m, and at 14 mm 29 rows =
    0.406 m, while the wheel's sinkage was read from 0.4 m: 8 mm too deep, 6 mm too shallow);
    whole-row bins are unchanged (the default wheel's 0.4 m at 20 mm)."""
    for dx in (0.02, 0.028, 0.014):
        sc = sph.wheel_test(CLAY, spacing=dx, travel=0.1)
        z = np.asarray(sc.state.x[: sc.cfg.n_soil, 1])
        assert abs(z.max() + 0.5 * dx - sc.meta["surface"]) <= 1e-12, dx
        s_top = -float(np.asarray(sc.state.sigma[int(np.argmax(z)), 1]))
        assert abs(s_top - float(CLAY.density) * 9.81 * 0.5 * dx) <= 1e-6 * s_top
        bottom = float(sc.state.body.centre[1]) - sc.meta["radius"]
        assert abs(bottom - sc.meta["surface"] - 0.5 * dx) <= 1e-12
        if dx == 0.02:   # a whole-row bin keeps its depth
            assert sc.meta["surface"] == 0.4
    for dx in (0.01, 0.013):
        sc = sph.plate_test(CLAY, plate_width=0.1, spacing=dx)
        z = np.asarray(sc.state.x[: sc.cfg.n_soil, 1])
        assert abs(z.max() + 0.5 * dx - sc.meta["surface"]) <= 1e-12, dx
    sc = sph.column_collapse(sph.SPH_SOILS["collapse-sand"], spacing=0.003)
    z = np.asarray(sc.state.x[: sc.cfg.n_soil, 1])
    assert abs(z.max() + 0.5 * 0.003 - sc.meta["height"]) <= 1e-12


def test_rut_and_bow_wave_of_a_lattice_with_known_surface():
    """A particle lattice (dx 10 mm) whose surface is 0.3 m, lowered by 30 mm from x = 0.58 m
    up to half a radius behind a wheel at x = 1 m (r 0.2 m; the rut is read from 1 to 3 radii
    behind), raised by 40 mm before 0.5 m (the soil pushed back at the start) and by a 50 mm
    heap 0.1–0.3 m ahead: read from the drive's start x = 0.6 m on, rut depth 30 mm, bow wave
    50 mm and heap area 0.05 × 0.2 m² exactly (surface rows on the lattice); read over the
    whole 1–3 radii the start's soil lifts the rut; from 0.85 m (past 1 radius behind) there is
    none to read (NaN); an untouched bed gives 0."""
    dx, r, surface = 0.01, 0.2, 0.3
    xs = np.arange(dx / 2, 2.0, dx)

    def bed(top):
        pts = [(x, z) for x in xs for z in np.arange(dx / 2, top(x), dx)]
        return np.array(pts)

    def shaped(x):
        if x < 0.5:
            return surface + 0.04
        if 0.58 <= x < 1.0 - 0.5 * r:
            return surface - 0.03
        if 1.1 <= x <= 1.3:
            return surface + 0.05
        return surface

    got = sph.rut_and_bow_wave(bed(shaped), (1.0, 0.5), r, surface, dx, x_from=0.6)
    assert abs(got["rut_depth_m"] - 0.03) <= 1e-9 and abs(got["bow_wave_m"] - 0.05) <= 1e-9
    assert abs(got["bow_wave_area_m2"] - 0.05 * 0.2) <= 1e-9
    whole = sph.rut_and_bow_wave(bed(shaped), (1.0, 0.5), r, surface, dx)
    assert whole["rut_depth_m"] < 0.02
    # no driven-over soil behind the wheel yet: no rut to read
    assert np.isnan(sph.rut_and_bow_wave(bed(shaped), (1.0, 0.5), r, surface, dx,
                                         x_from=0.85)["rut_depth_m"])
    flat = sph.rut_and_bow_wave(bed(lambda x: surface), (1.0, 0.5), r, surface, dx)
    assert abs(flat["rut_depth_m"]) <= 1e-9 and abs(flat["bow_wave_m"]) <= 1e-9
    assert flat["bow_wave_area_m2"] == 0.0


def test_column_deposit_toe_and_tip_of_a_known_wedge():
    """A lattice deposit (dx 5 mm) of height min(H, tan 14° · (0.36 m − x)) with a one-particle
    sheet ahead of it to 0.42 m: the runout (toe of the front slope) is 0.36 m within dx (the
    surface is the highest particle within ±dx of each abscissa: on a slope it reads up to
    dx·tan 14° high) and the slope 14° within 1°, whatever the sheet; the tip is the sheet's
    end, 0.42 m."""
    import types

    from diffterra.sph._results import column_result

    dx, h0, toe, slope = 0.005, 0.1, 0.36, math.tan(math.radians(14.0))

    def deposit(sheet_end):
        pts = []
        for x in np.arange(dx / 2, 0.5, dx):
            top = max(min(h0, slope * (toe - x)), dx if x < sheet_end else 0.0)
            pts += [(x, z) for z in np.arange(dx / 2, top, dx)]
        return np.array(pts)

    for sheet_end, tip in ((0.42, 0.42), (toe, None)):
        x = deposit(sheet_end)
        scene = types.SimpleNamespace(cfg=types.SimpleNamespace(spacing=dx, n_soil=len(x)),
                                      meta={"length": 0.2, "height": h0})
        got = column_result(scene, types.SimpleNamespace(x=x))
        assert abs(got["runout_m"] - toe) <= dx
        assert abs(got["slope_deg"] - 14.0) <= 1.0
        assert abs(got["relative_runout"] - (got["runout_m"] - 0.2) / 0.2) <= 1e-12
        if tip is not None:
            assert abs(got["tip_m"] - tip) <= 1e-9


# ---------------------------------------------------------------------------------------------
# CLI (tiny scene: contract keys and files; physics is checked by the slow tests below)

def test_wheel_run_cache_round_trip(tmp_path):
    """A run is stored under its parameters: the same call loads it (same numbers and
    snapshots, angles recomputed by the current rule equal the stored ones), another load
    misses (a second file); a snapshot renders as an RGBA image."""
    kw = dict(load=5000.0, slip=0.2, spacing=0.05, travel=0.05, depth=0.2, frames=4,
              snapshots=2, cache_dir=str(tmp_path))
    first = sph.wheel_run("clay-w20", **kw)
    again = sph.wheel_run("clay-w20", **kw)
    assert not first.cached and again.cached
    for key in ("sinkage_m", "drawbar_pull_N", "torque_Nm", "theta_f_deg", "steady"):
        assert again.summary[key] == first.summary[key] or (
            np.isnan(again.summary[key]) and np.isnan(first.summary[key])), key
    np.testing.assert_array_equal(again.snapshots[-1]["stress"], first.snapshots[-1]["stress"])
    np.testing.assert_array_equal(again.series["sinkage"], first.series["sinkage"])
    assert len(list(tmp_path.glob("wheel-*.npz"))) == 1
    # the paper's wheel as a diffterra.Wheel is the same run (the defaults are its size)
    assert sph.wheel_run("clay-w20", wheel=P.PAPER_WHEEL, **kw).cached
    with pytest.raises(ValueError, match="not both"):
        sph.wheel_run("clay-w20", wheel=P.PAPER_WHEEL, radius=0.3, **kw)
    other = sph.wheel_run("clay-w20", **{**kw, "load": 4000.0})
    assert not other.cached and len(list(tmp_path.glob("wheel-*.npz"))) == 2
    img = first.image(0)
    assert img.shape[2] == 4 and img.dtype == np.uint8


def test_batched_sweep_equals_one_at_a_time(tmp_path):
    """`wheel_runs` advances a sweep's uncached runs in one vmapped call: the same series and
    snapshots as `wheel_run` one at a time (to round-off), stored under the same cache key
    (a run cached beforehand loads; a single call afterwards finds a batched run)."""
    import shutil

    kw = dict(spacing=0.05, travel=0.05, depth=0.2, frames=4, snapshots=2)
    single_dir, batch_dir = tmp_path / "single", tmp_path / "batch"
    conds = [(5000.0, 0.1), (6000.0, 0.3)]
    single = [sph.wheel_run("clay-w20", load=w, slip=s, cache_dir=str(single_dir), **kw)
              for w, s in conds]
    batch_dir.mkdir()
    first = next(single_dir.glob("wheel-*.npz"))        # seed the batch cache with one run
    shutil.copy(first, batch_dir / first.name)
    batched = sph.wheel_runs("clay-w20", conds + [(4000.0, 0.2)], cache_dir=str(batch_dir),
                             batch=True, **kw)
    cached = [r.cached for r in batched]
    assert sum(cached[:2]) == 1 and not cached[2]
    assert all(r.summary["batch"] == 2 for r in batched if not r.cached)
    for a, b in zip(single, batched):
        assert (b.params["load"], b.params["slip"]) == (a.params["load"], a.params["slip"])
        for key in ("sinkage", "drawbar_pull", "torque", "vertical_force"):
            np.testing.assert_allclose(b.series[key], a.series[key], rtol=1e-9,
                                       atol=1e-9 * np.abs(a.series[key]).max(), err_msg=key)
        np.testing.assert_allclose(b.snapshots[-1]["stress"], a.snapshots[-1]["stress"],
                                   rtol=1e-9, atol=1e-6)
    assert sph.wheel_run("clay-w20", load=4000.0, slip=0.2, cache_dir=str(batch_dir),
                         **kw).cached


def test_wheel_runs_take_the_dimensions_defaults_and_the_cli_passes_them_on(monkeypatch):
    """Settings left out take `WHEEL_RUN_DEFAULTS` of the run's dimension: `--dim 3` on the
    command line, with no other setting, asks `wheel_run` for what the committed 3D grid ran
    (spacing, speed, travel, frames, snapshots, mass scaling of its CSV rows; travel until
    steady), `--dim 2` for the 2D rig's; no --dim is 3D; a given setting wins; a bad
    dimension or setting name is refused."""
    import csv
    import pathlib

    from diffterra import _compilation_cache
    from diffterra.sph import __main__ as cli
    from diffterra.sph import _runs

    seen = []

    def record(soil, **kw):   # stands in for the run: the CLI's arguments, then a clean exit
        seen.append(kw)
        raise ValueError("recorded")

    monkeypatch.setattr(_runs, "wheel_run", record)
    # main() switches JAX's persistent cache on: not in this test process
    monkeypatch.setattr(_compilation_cache, "enable_compilation_cache", lambda: None)
    keys = ("spacing", "speed", "travel", "frames", "snapshots", "mass_scale", "max_travel",
            "cfl")
    # --float32: main() would otherwise switch this test process to float64
    assert cli.main(["wheel", "--dim", "3", "--quiet", "--float32"]) == 2
    given = {k: seen[-1].get(k) for k in keys}
    asked = sph.wheel_run_settings(seen[-1]["dim"], **given)
    grid = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    rows = list(csv.DictReader(open(grid / "wheel3d_grid.csv")))
    # every grid row at one of the travels the default run tries, at its frames, and at
    # the settings the default run takes on its soil (the mass scaling is the soil's)
    tried = sph.wheel_travels(asked["travel"], asked["max_travel"], asked["frames"])
    assert tried[0] == (1.5, 60) and len(tried) > 1
    assert {row["soil"].split()[0] for row in rows} == {"clay-w20", "clay-w15"}
    for row in rows:
        on_soil = sph.wheel_run_settings(3, sph.SPH_SOILS[row["soil"].split()[0]], **given)
        assert (float(row["travel_m"]), int(row["frames"])) in tried, row
        assert {"spacing": float(row["spacing_m"]), "speed": float(row["speed_m_s"]),
                "snapshots": int(row["snapshots"]), "mass_scale": float(row["mass_scale"]),
                "cfl": float(row["cfl"])} \
            == {k: on_soil[k] for k in ("spacing", "speed", "snapshots", "mass_scale", "cfl")}
    assert cli.main(["wheel", "--dim", "2", "--quiet", "--float32", "--travel", "0.3"]) == 2
    two = sph.wheel_run_settings(seen[-1]["dim"], **{k: seen[-1].get(k) for k in keys})
    assert two["travel"] == 0.3 and two["mass_scale"] == 1.0 and two["spacing"] == 0.02
    assert two["max_travel"] == 0.3                   # a given travel is kept
    assert cli.main(["wheel", "--dim", "2", "--quiet", "--float32", "--cfl", "0.3"]) == 2
    assert sph.wheel_run_settings(2, cfl=seen[-1]["cfl"])["cfl"] == 0.3
    with pytest.raises(ValueError, match="cfl"):
        sph.wheel_run_settings(3, cfl=0.0)
    assert cli.main(["wheel", "--dim", "3", "--quiet", "--float32", "--travel", "1.0",
                     "--max-travel", "1.6"]) == 2
    assert (seen[-1]["travel"], seen[-1]["max_travel"]) == (1.0, 1.6)
    assert cli.main(["wheel", "--quiet", "--float32"]) == 2   # 3D unless --dim 2
    assert seen[-1]["dim"] == 3 and seen[-1]["travel"] is None
    with pytest.raises(ValueError, match="dim"):
        sph.wheel_run_settings(4)
    with pytest.raises(TypeError, match="radius"):
        sph.wheel_run_settings(3, radius=0.3)


def test_wheel_travels_schedule():
    """The travels a run tries until steady: steps of `WHEEL_TRAVEL_STEP` up to the longest,
    which is always the last, frames in proportion (the same travel per frame); a given
    travel without a given longest one is kept; a longest below the travel is refused."""
    step = sph.WHEEL_TRAVEL_STEP
    assert sph.wheel_travels(1.5, 1.5 + 2 * step, 60) == (
        (1.5, 60), (1.5 + step, round(60 * (1.5 + step) / 1.5)),
        (1.5 + 2 * step, round(60 * (1.5 + 2 * step) / 1.5)))
    assert sph.wheel_travels(0.8, 0.8, 40) == ((0.8, 40),)
    assert sph.wheel_travels(1.0, 1.2, 10) == ((1.0, 10), (1.2, 12))
    assert sph.wheel_run_settings(3, travel=1.0)["max_travel"] == 1.0
    assert sph.wheel_run_settings(2)["max_travel"] == sph.wheel_run_settings(2)["travel"]
    with pytest.raises(ValueError, match="max_travel"):
        sph.wheel_run_settings(3, travel=2.0, max_travel=1.0)


def test_wheel_runs_rerun_longer_until_steady(monkeypatch):
    """Travel until steady: the runs of a stage that are steady are kept; the others, and only
    they, go to the next travel with frames in proportion; the run returned is the first
    steady one, else the one at the longest travel; a given travel is not extended."""
    from diffterra.sph import _runs

    asked = []
    steady_from = {(5000.0, 0.2): 1.5, (7000.0, 0.2): 2.0, (7000.0, 0.4): 99.0}

    def fake(sp, params, cache_dir, progress, batch):   # steady from a travel per condition
        asked.append([(p["load"], p["slip"], p["travel"], p["frames"]) for p in params])
        return [types.SimpleNamespace(params=p, summary={"steady": p["travel"] >= steady_from[
            (p["load"], p["slip"])], "wall_s": 100.0 * p["travel"], "particles": 10,
            "wall_particles": 5, "steps": int(1000 * p["travel"])}) for p in params]

    monkeypatch.setattr(_runs, "_wheel_runs_of", fake)
    runs = sph.wheel_runs("clay-w20", list(steady_from), dim=3, float32=True)
    assert asked == [[(5000.0, 0.2, 1.5, 60), (7000.0, 0.2, 1.5, 60), (7000.0, 0.4, 1.5, 60)],
                     [(7000.0, 0.2, 2.0, 80), (7000.0, 0.4, 2.0, 80)],
                     [(7000.0, 0.4, 2.5, 100)]]
    assert [r.params["travel"] for r in runs] == [1.5, 2.0, 2.5]
    assert [r.summary["steady"] for r in runs] == [True, True, False]
    assert [len(r.summary.get("shorter_travels", [])) for r in runs] == [0, 1, 2]
    assert [d["steady"] for d in runs[2].summary["shorter_travels"]] == [False, False]
    # what the reruns' shorter runs cost goes to the summaries CSV (the grids' totals)
    from diffterra.calibrate._summaries import shorter_costs
    assert [shorter_costs(r.summary) for r in runs] == [
        (0.0, 0.0), (150.0, 15 * 1500.0), (350.0, 15 * 3500.0)]
    # one run alone takes the same path; the rerun's key is that of a run asked for 2 m
    asked.clear()
    one = sph.wheel_run("clay-w20", load=7000.0, slip=0.2, dim=3, float32=True)
    direct = sph.wheel_run("clay-w20", load=7000.0, slip=0.2, dim=3, float32=True,
                           travel=2.0, frames=80)
    assert one.params == direct.params and asked[-1] == [(7000.0, 0.2, 2.0, 80)]
    asked.clear()
    sph.wheel_runs("clay-w20", [(7000.0, 0.4)], dim=3, float32=True, travel=1.5)
    assert asked == [[(7000.0, 0.4, 1.5, 60)]]


JSON_KEYS = ("sinkage_m", "drawbar_pull_N", "torque_Nm", "vertical_force_N", "theta_f_deg",
             "theta_m_deg", "theta_r_deg", "steady", "particles", "steps", "wall_s")


def test_cli_wheel_json_and_outputs(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "diffterra.sph", "wheel", "--dim", "2", "--soil", "clay-w20",
         "--load", "5000", "--slip", "0.2", "--spacing", "0.04", "--travel", "0.05",
         "--depth", "0.2", "--frames", "8", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    for key in JSON_KEYS:
        assert key in res
    assert res["particles"] > 0 and res["steps"] > 0 and res["wall_s"] > 0
    assert isinstance(res["steady"], bool)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == ["t_s", "x_m", "sinkage_m", "drawbar_pull_N", "vertical_force_N",
                      "torque_Nm", "omega_rad_s"]
    assert (out / "rim_profile.csv").exists() and (out / "result.json").exists()
    snaps = sorted((out / "snapshots").glob("frame_*.png"))
    assert snaps and all(p.with_suffix(".npz").exists() for p in snaps)
    bad = subprocess.run([sys.executable, "-m", "diffterra.sph", "wheel", "--slip", "1.5"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "slip" in bad.stderr and "Traceback" not in bad.stderr
    for argv in (["--dim", "2", "--mass-scale", "4"], ["--mass-scale", "0.5"]):
        bad = subprocess.run([sys.executable, "-m", "diffterra.sph", "wheel", *argv],
                             capture_output=True, text=True, timeout=300)
        assert bad.returncode == 2 and "mass_scale" in bad.stderr, (argv, bad.stderr)
        assert "Traceback" not in bad.stderr


PLATE_JSON_KEYS = ("plate_width_m", "k_Pa_per_m_n", "n", "r2", "max_sinkage_m", "particles",
                   "steps", "wall_s")


def test_plate_run_round_trips_the_cache_and_the_cli_keeps_its_keys(tmp_path, monkeypatch):
    """`sph.plate_run` → a frozen `PlateRun`: a second call loads it from the cache (every
    field equal, `cached` set); its pressure–sinkage curve starts at the surface and ends at
    the asked sinkage; the plate CLI's JSON record keeps its keys and reads the same cached
    run. A field lost between the run and its cache record fails here."""
    import json
    import subprocess
    import sys

    kw = dict(plate_width=0.1, spacing=0.02, max_sinkage=0.03, rate=0.1, frames=12)
    first = sph.plate_run("clay-w20", cache_dir=str(tmp_path), **kw)
    again = sph.plate_run("clay-w20", cache_dir=str(tmp_path), **kw)
    assert isinstance(first, sph.PlateRun) and not first.cached and again.cached
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.k = 0.0
    for f in dataclasses.fields(sph.PlateRun):
        a, b = getattr(first, f.name), getattr(again, f.name)
        if f.name != "cached":
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=f.name)
    assert first.sinkage[0] < 0.5 * kw["spacing"]
    assert first.max_sinkage == pytest.approx(kw["max_sinkage"], abs=0.25 * kw["spacing"])
    assert first.pressure[-1] > 0 and np.isfinite([first.k, first.n, first.r2]).all()
    monkeypatch.setenv("DIFFTERRA_CACHE", str(tmp_path / "cli"))
    proc = subprocess.run(
        [sys.executable, "-m", "diffterra.sph", "plate", "--soil", "clay-w20", "--plate-width",
         "0.1", "--spacing", "0.02", "--max-sinkage", "0.03", "--rate", "0.1", "--frames", "12",
         "--json"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert set(PLATE_JSON_KEYS) <= set(res)
    assert res["k_Pa_per_m_n"] == pytest.approx(first.k, rel=1e-9)
    assert res["n"] == pytest.approx(first.n, rel=1e-9)


# ---------------------------------------------------------------------------------------------
# validation (slow)


@pytest.fixture(scope="module")
def collapse_runs():
    from diffterra.sph._results import column_result

    sand = sph.SPH_SOILS["collapse-sand"]
    out = {}
    for dx in (0.01, 0.005, 0.0025):
        sc = sph.column_collapse(sand, spacing=dx)
        state, _ = sph.run(sc, 0.6, frames=3)
        out[dx] = column_result(sc, state)
    return out


@pytest.mark.slow
def test_column_collapse_keeps_an_undisturbed_core(collapse_runs):
    """Dry column L0 = 0.2 m, H = 0.1 m: the final height at the wall stays ≈ H."""
    for dx in (0.005, 0.0025):
        assert abs(collapse_runs[dx]["final_height_m"] - 0.1) <= 0.05 * 0.1


@pytest.mark.slow
def test_column_collapse_runout_in_scaling_band_and_converges(collapse_runs):
    """(L∞ − L0)/L0 = λ·a, λ 1.2–1.8 (Lube et al. 2005, Lajeunesse et al. 2005), a = 0.5, i.e.
    L∞ 0.32–0.38 m, and the runout changes less from dx = 5 → 2.5 mm than from 10 → 5 mm.
    L∞ is the toe of the deposit's front slope (`column_result`); the deposit's surface itself
    converges: within 2 % of H between dx = 5 and 2.5 mm wherever both are above 0.1 H."""
    run = {dx: r["runout_m"] for dx, r in collapse_runs.items()}
    for dx in (0.005, 0.0025):
        assert 0.32 <= run[dx] <= 0.38
    assert abs(run[0.0025] - run[0.005]) < abs(run[0.005] - run[0.01])
    a, b = collapse_runs[0.005], collapse_runs[0.0025]
    x = a["profile_x_m"]
    hb = np.interp(x, b["profile_x_m"], b["profile_h_m"])
    body = (a["profile_h_m"] > 0.01) & (hb > 0.01)
    assert body.sum() >= 50                      # ≥ 0.25 m of deposit compared
    assert np.mean(np.abs(a["profile_h_m"][body] - hb[body])) <= 0.02 * 0.1


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="perfectly plastic Drucker–Prager (the paper's soil, no "
                   "hardening): the pressure saturates at the bearing capacity after a few mm "
                   "(clay-w20: n 0.18 / 0.10, R² 0.94 / 0.72 at b = 0.1 / 0.2 m, plateau "
                   "85–100 kPa; python -m diffterra.calibrate, report.md; the plateau is "
                   "Prandtl's, see the bearing-capacity test); with the optional compaction cap "
                   "the Bekker form holds (next test)")
def test_plate_curve_follows_bekker_form():
    from diffterra.sph._results import plate_curve

    for width in (0.1, 0.2):
        sc = sph.plate_test(CLAY, plate_width=width, spacing=0.01)
        _, series = sph.run(sc, sc.meta["duration"], frames=30)
        curve = plate_curve(sc, series)
        assert curve["r2"] >= 0.98, curve["r2"]


@pytest.mark.slow
def test_plate_curve_with_compaction_cap_follows_bekker_form():
    """20 % clay with the compaction cap (p_c0 = 10 kPa, λ* = 0.05: assumed values, not the
    paper's): strip plates of 0.1 and 0.2 m (10 particles across each) to 50 mm follow
    p = k zⁿ with R² ≥ 0.98 (log–log), and the two widths give kc, kφ, n (Bekker's
    regression) with kc/b + kφ > 0 at both widths and 0 < n < 1."""
    from diffterra.sph._results import plate_curve
    from inverse import PlateCurves, plate_regression

    soil = CLAY.replace(cap_pressure=10e3, compression_index=0.05)
    widths, zs, ps = [], [], []
    for width in (0.1, 0.2):
        sc = sph.plate_test(soil, plate_width=width, spacing=width / 10, rate=0.1,
                            max_sinkage=0.05)
        assert sc.cfg.cap
        _, series = sph.run(sc, sc.meta["duration"], frames=25)
        curve = plate_curve(sc, series)
        assert curve["r2"] >= 0.98, (width, curve["r2"])
        sel = (curve["sinkage"] > width / 10) & (curve["pressure"] > 0)
        widths += [width] * int(sel.sum())
        zs += list(curve["sinkage"][sel])
        ps += list(curve["pressure"][sel])
    kc, kphi, n, r2, _ = plate_regression(PlateCurves.create(widths, zs, ps))
    assert 0 < n < 1 and r2 >= 0.98
    assert kc / 0.1 + kphi > 0 and kc / 0.2 + kphi > 0


def _bearing_pressure(soil, width=0.1, spacing=0.01):
    """Mean plate pressure [Pa] over sinkage 0.05–0.1 × width (the plateau after yield)."""
    from diffterra.sph._results import plate_curve

    sc = sph.plate_test(soil, plate_width=width, spacing=spacing, rate=0.1,
                        max_sinkage=0.12 * width, art_stress=0.3)
    _, series = sph.run(sc, sc.meta["duration"], frames=30)
    curve = plate_curve(sc, series)
    z, p = curve["sinkage"], curve["pressure"]
    sel = (z >= 0.05 * width) & (z <= 0.1 * width)
    assert sel.sum() >= 5
    return float(p[sel].mean())


@pytest.mark.slow
def test_strip_plate_reaches_prandtl_bearing_capacity():
    """Smooth rigid strip on undrained clay (φ = 0, c = 10 kPa, associated since ψ = φ):
    Prandtl's (2 + π) c = 51.4 kPa within 4 % (10 particles across the plate); and on the
    20 % clay preset (c 4.81 kPa, φ 20.3°, ψ = 0) Prandtl–Terzaghi c·Nc + ½ γ B Nγ (Nc 15.2,
    Nγ between the Meyerhof and Vesić forms) within 7 % (non-associated flow lowers it)."""
    import math

    tresca = sph.SPHSoil(E=3.3e6, poisson=0.43, density=1850.0, c=10e3, phi=0.0)
    assert abs(_bearing_pressure(tresca) / ((2 + math.pi) * 10e3) - 1) <= 0.04
    phi = float(CLAY.phi)
    nq = math.exp(math.pi * math.tan(phi)) * math.tan(math.pi / 4 + phi / 2) ** 2
    nc = (nq - 1) / math.tan(phi)
    gamma_b = float(CLAY.density) * 9.81 * 0.1
    low = float(CLAY.c) * nc + 0.5 * gamma_b * 1.5 * (nq - 1) * math.tan(phi)
    high = float(CLAY.c) * nc + 0.5 * gamma_b * 2 * (nq + 1) * math.tan(phi)
    p = _bearing_pressure(CLAY)
    assert 0.93 * low <= p <= 1.07 * high, (p, low, high)


@pytest.fixture(scope="module")
def wheel_matrix():
    """The four corner runs of the calibration grid with the calibration's wheel settings
    (`diffterra.calibrate.Plan`: 80 frames, angles over the last 32), run here (no cache)."""
    from diffterra.calibrate import Plan

    kw = Plan().wheel_settings()
    return {(load, slip): sph.wheel_run("clay-w20", load=load, slip=slip, **kw).summary
            for load in (5000.0, 7000.0) for slip in (0.1, 0.4)}


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="measured (benchmarks/results/steady.md, solver 2026-12-14a, 80 "
                   "frames, steady detector with interp ends): the orderings hold (sinkage "
                   "34.0 / 60.5 / 68.1 / 105.5 mm for 5000 N 0.1/0.4, 7000 N 0.1/0.4; pull "
                   "−257 → +106 N and −1004 → −756 N; Fz within 1.8 %), but 5000 N / 0.4 is "
                   "not steady after 0.8 m (nor over 1.6 m); at 7000 N the plane-strain wheel "
                   "bulldozes, its heap growing by 27–31 mm of soil per metre; open in the SPH "
                   "issue")
def test_wheel_physical_sanity(wheel_matrix):
    """20 % clay: sinkage grows with load and with slip, drawbar pull grows with slip, the
    vertical force balances the load within 5 % in the steady window."""
    r = wheel_matrix
    for slip in (0.1, 0.4):
        assert r[(7000.0, slip)]["sinkage_m"] > r[(5000.0, slip)]["sinkage_m"]
    for load in (5000.0, 7000.0):
        assert r[(load, 0.4)]["sinkage_m"] > r[(load, 0.1)]["sinkage_m"]
        assert r[(load, 0.4)]["drawbar_pull_N"] > r[(load, 0.1)]["drawbar_pull_N"]
    for (load, _), res in r.items():
        assert res["steady"], (load, res)
        assert abs(res["vertical_force_N"] - load) <= 0.05 * load


@pytest.mark.slow
def test_wheel_sinkage_jvp_matches_finite_differences():
    """Forward-mode derivative of the sinkage through a whole (short) wheel rollout, ~2900
    steps with neighbour rebuilds and contact, w.r.t. c and φ: finite and within 2 % of
    central FD at a step of 1e-4 of the value. The rollout is piecewise smooth (contact and
    stick/slip switches), so wider steps average over its kinks (measured, solver 2026-12-14a,
    d sinkage / dc: jvp −6.003e-6; FD −5.77e-6 / −5.84e-6 / −6.008e-6 m/Pa at 1e-2 / 1e-3 /
    1e-4; φ: −0.1259 against −0.1186 / −0.1195 / −0.1259 m/rad; the earlier friction law
    likewise, 5 % off at 1e-3): the jvp is the limit the FD quotients approach."""
    sc = sph.wheel_test(CLAY, spacing=0.04, travel=0.05, depth=0.2)

    def sinkage(value, name):
        state, _ = sph.run(sc, sc.meta["duration"], frames=4,
                           soil=sc.soil.replace(**{name: value}))
        return sc.meta["surface"] - (state.body.centre[1] - sc.meta["radius"])

    for name in ("c", "phi"):
        x0 = float(getattr(CLAY, name))
        _, tangent = jax.jvp(lambda v: sinkage(v, name), (jnp.asarray(x0),), (jnp.asarray(1.0),))
        h = 1e-4 * x0
        fd = (float(sinkage(x0 + h, name)) - float(sinkage(x0 - h, name))) / (2 * h)
        assert np.isfinite(float(tangent))
        assert abs(float(tangent) - fd) <= 0.02 * abs(fd), (name, float(tangent), fd)
