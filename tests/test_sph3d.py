"""3D building blocks of the SPH clay solver (the wheel scene in 3D): the return onto the
paper's Abaqus Drucker–Prager cone (Table 2: β, Kt, σ0; ψ = 0), checked against the cone's
definition, the 2D solver's circular-cone return and the plane-strain Mohr–Coulomb match."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffterra import soil as S
from diffterra import sph
from diffterra.sph import _solver

CLAY = {"c": 4.1e3, "phi": np.radians(17.5)}  # the paper's 20 % clay (Table 3)
DP = S.abaqus_drucker_prager(CLAY["c"], CLAY["phi"])
BETA, KT, SIGMA0 = float(DP.beta), float(DP.flow_stress_ratio), float(DP.yield_stress)


def _tensor(s6):
    sxx, syy, szz, sxy, sxz, syz = s6
    return np.array([[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]])


def _measures(s6, kt):
    """p, q, t from the principal stresses (an independent route: eigenvalues, Lode angle)."""
    lam = np.linalg.eigvalsh(_tensor(s6))
    p = -lam.mean()
    dev = lam + p
    q = np.sqrt(1.5 * np.sum(dev**2))
    r3 = 13.5 * np.prod(dev)       # r³ = (9/2) tr(S³) = (27/2) det S
    t = 0.5 * q * (1 + 1 / kt - (1 - 1 / kt) * (r3 / q**3 if q > 0 else 0.0))
    return p, q, t


def test_cone_measures_in_triaxial_compression_and_extension():
    # tension positive: compression along z (σ3 most compressive) and extension along x
    compression = jnp.array([-10e3, -10e3, -40e3, 0.0, 0.0, 0.0])
    extension = jnp.array([-10e3, -40e3, -40e3, 0.0, 0.0, 0.0])
    for s6, t_over_q in ((compression, 1.0), (extension, 1.0 / KT)):
        p, q, t = (float(x) for x in _solver.cone_measures(s6, KT))
        assert q == pytest.approx(30e3, rel=1e-12)
        assert t == pytest.approx(t_over_q * q, rel=1e-12)
    assert float(_solver.cone_measures(compression, KT)[0]) == pytest.approx(20e3, rel=1e-12)


def test_cone_measures_against_principal_stresses():
    rng = np.random.default_rng(1)
    sig = rng.normal(scale=30e3, size=(200, 6)) - np.array([20e3] * 3 + [0] * 3)
    p, q, t = (np.asarray(x) for x in _solver.cone_measures(jnp.asarray(sig), KT))
    ref = np.array([_measures(s, KT) for s in sig])
    np.testing.assert_allclose(np.stack([p, q, t], 1), ref, rtol=1e-9, atol=1e-6)


def _yield(sig):
    p, _, t = (np.asarray(x) for x in _solver.cone_measures(jnp.asarray(sig), KT))
    tan_b = np.tan(BETA)
    d = (1 - tan_b / 3) * SIGMA0
    return t - p * tan_b - d, p, d / tan_b


def test_return_map_3d_lands_on_the_cone_keeps_the_lode_angle_and_is_idempotent():
    rng = np.random.default_rng(0)
    sig = rng.normal(scale=30e3, size=(3000, 6)) - np.array([20e3] * 3 + [0] * 3)
    out = np.asarray(_solver.return_map_3d(jnp.asarray(sig), BETA, KT, SIGMA0))
    f_in, p_in, apex = _yield(sig)
    f_out, p_out, _ = _yield(out)
    d = (1 - np.tan(BETA) / 3) * SIGMA0
    assert f_out.max() < 1e-9 * d
    assert p_out.min() >= -apex * (1 + 1e-12)                 # tension cut at the apex
    inside = f_in <= 0
    np.testing.assert_array_equal(out[inside], sig[inside])
    plastic = ~inside & (p_in > -apex)
    np.testing.assert_allclose(f_out[plastic], 0.0, atol=1e-9 * d)
    np.testing.assert_allclose(p_out[plastic], p_in[plastic], rtol=1e-12)  # ψ = 0: p kept
    # the Lode angle is kept: (r/q)³ before and after
    def lode(s):
        return np.array([13.5 * np.prod(np.linalg.eigvalsh(_tensor(x)) + _measures(x, KT)[0])
                         / _measures(x, KT)[1] ** 3 for x in s])
    k = np.flatnonzero(plastic)[:200]
    np.testing.assert_allclose(lode(out[k]), lode(sig[k]), atol=1e-9)
    again = np.asarray(_solver.return_map_3d(jnp.asarray(out), BETA, KT, SIGMA0))
    np.testing.assert_allclose(again, out, rtol=1e-12, atol=1e-6)


def test_circular_cone_is_the_2d_return():
    """Kt = 1 makes the cone circular: q = p tan β + d, i.e. the 2D solver's
    α_φ I1 + √J2 − k_c = 0 with α_φ = tan β/(3√3), k_c = d/√3 — both returns agree on
    stresses with σxy = σyz = 0 (the 2D layout is (σxx, σzz, σxz, σyy)), apex included."""
    rng = np.random.default_rng(2)
    s4 = rng.normal(scale=30e3, size=(2000, 4)) - np.array([20e3, 20e3, 0.0, 20e3])
    s6 = np.stack([s4[:, 0], s4[:, 3], s4[:, 1], 0 * s4[:, 0], s4[:, 2], 0 * s4[:, 0]], 1)
    tan_b = np.tan(BETA)
    d = (1 - tan_b / 3) * SIGMA0
    out2 = np.asarray(_solver.return_map(jnp.asarray(s4), tan_b / (3 * np.sqrt(3)),
                                         d / np.sqrt(3)))
    out3 = np.asarray(_solver.return_map_3d(jnp.asarray(s6), BETA, 1.0, SIGMA0))
    np.testing.assert_allclose(out3[:, [0, 2, 4, 1]], out2, rtol=1e-10, atol=1e-6)
    np.testing.assert_array_equal(out3[:, [3, 5]], 0.0)


def test_plane_strain_flow_matches_the_mohr_coulomb_equivalent():
    """Non-dilatant plane-strain flow keeps s_yy = 0 (J3 = 0); on the cone such a state
    satisfies √J2 = c' cos φ' + p sin φ' with (c', φ') = abaqus_plane_strain_mohr_coulomb,
    derived there by hand from the same cone."""
    c2, phi2 = (float(x) for x in S.abaqus_plane_strain_mohr_coulomb(DP))
    rng = np.random.default_rng(3)
    sxx, szz = -20e3 + rng.normal(scale=30e3, size=(2, 500))
    sxz = rng.normal(scale=20e3, size=500)
    syy = 0.5 * (sxx + szz)                                     # s_yy = 0
    s6 = np.stack([sxx, syy, szz, 0 * sxx, sxz, 0 * sxx], 1)
    out = np.asarray(_solver.return_map_3d(jnp.asarray(s6), BETA, KT, SIGMA0))
    f_in, p_in, apex = _yield(s6)
    plastic = (f_in > 0) & (p_in > -apex)
    assert plastic.sum() > 100
    o = out[plastic]
    p = -o[:, :3].sum(1) / 3
    np.testing.assert_allclose(o[:, 1] + p, 0.0, atol=1e-9 * 1e4)      # still s_yy = 0
    sqrt_j2 = np.sqrt(0.25 * (o[:, 0] - o[:, 2]) ** 2 + o[:, 4] ** 2)
    np.testing.assert_allclose(sqrt_j2, c2 * np.cos(phi2) + p * np.sin(phi2), rtol=1e-10)


def test_return_map_3d_derivatives_finite_at_hydrostatic_stress():
    iso = jnp.array([-1e4, -1e4, -1e4, 0.0, 0.0, 0.0])
    jac = jax.jacfwd(lambda s: _solver.return_map_3d(s, BETA, KT, SIGMA0))(iso)
    assert np.all(np.isfinite(np.asarray(jac)))
    g = jax.grad(lambda s0: _solver.return_map_3d(jnp.array([5e4, 0, 0, 1e4, 0, 0]), BETA, KT,
                                                  s0).sum())(SIGMA0)
    assert np.isfinite(float(g))


def test_cone_of_a_plane_strain_soil_is_the_papers_table2_cone():
    """`cone_of` inverts `abaqus_plane_strain_mohr_coulomb`; for the 20 % clay preset (whose
    c, φ are the plane-strain strength of the paper's cone) with the paper's Kt it gives back
    the cone of eqs. 21–23 from Table 3 (the preset rounds c to 0.1 Pa, φ to 1e-6 rad)."""
    soil = sph.SPH_SOILS["clay-w20"]
    assert float(soil.flow_stress_ratio) == pytest.approx(KT, abs=1e-6)   # eq. 21, lab φ
    cone = _solver.cone_of(soil)
    c2, phi2 = S.abaqus_plane_strain_mohr_coulomb(cone)
    assert float(c2) == pytest.approx(float(soil.c), rel=1e-12)
    assert float(phi2) == pytest.approx(float(soil.phi), rel=1e-12)
    assert float(cone.beta) == pytest.approx(BETA, rel=1e-5)
    assert float(cone.yield_stress) == pytest.approx(SIGMA0, rel=1e-5)


def test_geostatic_column_at_rest_in_3d():
    """3D: vertical stress = ρ g depth within 3 % away from the walls after 0.03 s, no drift
    (the 3D kernel normalisation, lattice gradient scale, cell list, stress divergence and
    wall extrapolation together; the 2D twin is tests/test_sph.py)."""
    soil = sph.SPH_SOILS["clay-w20"]
    sc = sph.geostatic_bin_3d(soil, length=0.1, breadth=0.1, depth=0.1, spacing=0.01)
    state, _ = sph.run(sc, 0.03, frames=1)
    ns = sc.cfg.n_soil
    x = np.asarray(state.x[:ns])
    s = np.asarray(state.sigma[:ns])
    depth = 0.1 - x[:, 2]
    away = ((x[:, 0] > 0.03) & (x[:, 0] < 0.07) & (np.abs(x[:, 1]) < 0.02) & (depth > 0.02)
            & (x[:, 2] > 0.03))
    assert away.sum() >= 50
    ratio = -s[away, 2] / (float(soil.density) * 9.81 * depth[away])
    assert np.all(np.abs(ratio - 1.0) < 0.03), (ratio.min(), ratio.max())
    drift = np.abs(x - np.asarray(sc.state.x[:ns])).max()
    assert drift < 0.01 * sc.cfg.spacing
    assert np.abs(np.asarray(state.v[:ns])).max() < 5e-3


def test_each_soil_is_mass_scaled_to_the_same_wave_speed():
    """`sph.wheel_mass_scale`: (c_p / 25 m/s)² to a whole number, c_p from the Lamé
    constants (M = λ + 2G, an independent form of `p_wave_speed`'s): the paper's 20 % clay
    × 8 and its stiffer 15 % clay × 12, whose 3D wheel scenes then step within 1 % of one
    time step (the point of the rule); a soil slower than the target is not scaled; a given
    mass_scale wins; 2D has none; a bad target speed is refused."""
    for name, want in (("clay-w20", 8.0), ("clay-w15", 12.0)):
        s = sph.SPH_SOILS[name]
        e, nu, rho = float(s.E), float(s.poisson), float(s.density)
        lam, g = e * nu / ((1 + nu) * (1 - 2 * nu)), e / (2 * (1 + nu))
        assert sph.p_wave_speed(s) == pytest.approx(np.sqrt((lam + 2 * g) / rho), rel=1e-12)
        assert sph.wheel_mass_scale(s) == round(sph.p_wave_speed(s) ** 2 / 25.0**2) == want
        assert sph.wheel_run_settings(3, s)["mass_scale"] == want
        assert sph.wheel_run_settings(3, s, mass_scale=4.0)["mass_scale"] == 4.0
        assert sph.wheel_run_settings(2, s)["mass_scale"] == 1.0
    kw = dict(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.02, depth=0.08,
              breadth=0.2, settle=0.04, ramp=0.02, symmetry=True)
    dts = [sph.wheel_test_3d(sph.SPH_SOILS[n], mass_scale=sph.wheel_mass_scale(
        sph.SPH_SOILS[n]), **kw).cfg.dt for n in ("clay-w20", "clay-w15")]
    assert abs(dts[1] / dts[0] - 1.0) < 0.01, dts
    soft = sph.SPH_SOILS["clay-w20"].replace(E=0.1e6)    # c_p 12 m/s < 25 m/s
    assert sph.wheel_mass_scale(soft) == 1.0
    assert sph.wheel_mass_scale(sph.SPH_SOILS["clay-w20"], wave_speed=71.27 / 2) == 4.0
    with pytest.raises(ValueError, match="wave_speed"):
        sph.wheel_mass_scale(soft, wave_speed=0.0)
    assert sph.wheel_run_settings(3)["mass_scale"] is None   # no soil: the soil's, later


def test_mass_scaling_keeps_the_weight_and_halves_the_steps():
    """`mass_scale` = 4 on a tiny 3D wheel scene: about twice the time step (the CFL limit
    goes with √ρ), the same initial geostatic stress, the wheel's mass 4× with its load kept. After
    0.04 s (the wheel pressing in) the soil away from the wheel still carries its own weight,
    σzz = ρ g depth within 3 % with ρ the soil's (not the scaled inertia's) and the wheel's
    frame-mean vertical force is within 10 % of the unscaled run's: a scaled density that
    also scaled the weight (or gravity not scaled back) fails either."""
    soil = sph.SPH_SOILS["clay-w20"]
    kw = dict(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.02, depth=0.08,
              breadth=0.2, settle=0.04, ramp=0.02, symmetry=True)
    one = sph.wheel_test_3d(soil, **kw)
    four = sph.wheel_test_3d(soil, mass_scale=4.0, **kw)
    # dt = cfl h / (c_p + wheel speeds): c_p halves, the speeds (< 1 m/s) do not
    assert 1.95 < four.cfg.dt / one.cfg.dt <= 2.0
    assert four.cfg.gravity == pytest.approx(9.81 / 4.0, rel=1e-12)
    assert float(four.state.body.mass) == pytest.approx(4.0 * float(one.state.body.mass))
    assert float(four.state.body.load) == float(one.state.body.load)
    np.testing.assert_allclose(np.asarray(four.state.sigma), np.asarray(one.state.sigma),
                               rtol=1e-12, atol=1e-9)
    with pytest.raises(ValueError, match="mass_scale"):
        sph.wheel_test_3d(soil, mass_scale=0.5, **kw)
    # beyond × 4 the neighbour lists are rebuilt √ more often (`wheel_rebuild_every`): the
    # time between rebuilds, and the particle speed the skin holds for, stay × 4's (to
    # within half a step's rounding); 20 steps at CFL 0.2 up to × 4
    sixteen = sph.wheel_test_3d(soil, mass_scale=16.0, **kw)
    assert one.cfg.rebuild_every == four.cfg.rebuild_every == 20
    between = [sc.cfg.rebuild_every * sc.cfg.dt for sc in (four, sixteen)]
    assert abs(between[1] - between[0]) <= 0.5 * sixteen.cfg.dt
    out = {}
    for name, sc in (("one", one), ("four", four)):
        state, series = sph.run(sc, 0.04, frames=2)
        ns = sc.cfg.n_soil
        x, s = np.asarray(state.x[:ns]), np.asarray(state.sigma[:ns])
        depth = sc.meta["surface"] - x[:, 2]
        away = (np.abs(x[:, 0] - float(sc.state.body.centre[0])) > 0.15) & (depth > 0.02) & (
            x[:, 2] > 0.03) & (x[:, 0] > 0.03) & (x[:, 1] < 0.06)
        assert away.sum() >= 10, name
        ratio = -s[away, 2] / (float(soil.density) * 9.81 * depth[away])
        assert np.all(np.abs(ratio - 1.0) < 0.03), (name, ratio.min(), ratio.max())
        out[name] = float(np.asarray(series["mean_force"])[-1, 2])
    assert out["four"] == pytest.approx(out["one"], rel=0.10), out


def test_wheel_bin_breadth_is_the_bin_the_scene_builds():
    """The breadth `sph.wheel_bin_breadth` reports is where the scene's soil ends and its
    side wall begins: the soil's outer column sits half a row inside y = breadth / 2, the
    wall's first column half a row outside, for the paper's 570 mm, which is not whole rows
    of 30 mm (9.5 a side: rounded up) nor of 25 mm (11.4: rounded down)."""
    soil = sph.SPH_SOILS["clay-w20"]
    for breadth, dx in ((0.57, 0.03), (0.57, 0.025)):
        sc = sph.wheel_test_3d(soil, load=5000.0, spacing=dx, travel=0.0, breadth=breadth,
                               symmetry=True, settle=0.01, ramp=0.01, dtype=jnp.float32)
        half = 0.5 * sph.wheel_bin_breadth(breadth, dx)
        x = np.asarray(sc.state.x)
        ns = sc.cfg.n_soil
        assert x[:ns, 1].max() == pytest.approx(half - 0.5 * dx, abs=1e-6)
        assert x[:ns, 1].min() == pytest.approx(0.5 * dx, abs=1e-6)
        side = x[ns:][x[ns:, 2] > 0.0]       # the walls beside the soil (above the floor)
        assert side[side[:, 1] > half - 1e-6, 1].min() == pytest.approx(half + 0.5 * dx,
                                                                        abs=1e-6)
        assert abs(2 * half - breadth) <= dx + 1e-9   # the half to the nearest whole rows
        assert sc.meta["breadth"] == pytest.approx(2 * half)
    assert sph.wheel_bin_breadth(0.57, 0.03) == pytest.approx(0.6)
    assert sph.wheel_bin_breadth(0.57, 0.025) == pytest.approx(0.55)


def test_3d_config_refuses_what_it_does_not_model_yet():
    with pytest.raises(ValueError, match="no plate"):
        _solver.Config(spacing=0.01, dt=1e-5, n_soil=1, n_wall=0, domain=(0, 1) * 3, dim=3,
                       body=sph.StripPlate(0.1, 0.02))
    with pytest.raises(ValueError, match="6 bounds"):
        _solver.Config(spacing=0.01, dt=1e-5, n_soil=1, n_wall=0, domain=(0, 1, 0, 1), dim=3)


def test_wheel_sdf_3d_distances_and_normals():
    """The flat-sided cylinder (axis y, r = 0.4, half width 0.1): distances and normals at
    points off the tread, off a side, beyond the edge (corner) and inside."""
    pts = jnp.array([[0.0, 0.0, -0.45],      # under the tread: 5 cm out, normal −z
                     [0.0, 0.15, 0.0],       # beside a flat side: 5 cm out, normal +y
                     [0.43, -0.14, 0.0],     # beyond the edge: √(0.03² + 0.04²) = 5 cm
                     [0.0, 0.05, -0.38],     # inside: 2 cm under the tread, 5 cm from a side
                     [0.0, -0.09, 0.0]])     # inside: 1 cm from the side y = −0.1
    d, n = _solver._wheel_sdf_3d(pts, 0.4, 0.1)
    np.testing.assert_allclose(d, [0.05, 0.05, 0.05, -0.02, -0.01], atol=1e-12)
    np.testing.assert_allclose(n[0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(n[1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(n[2], [0.6, -0.8, 0], atol=1e-12)
    np.testing.assert_allclose(n[3], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(n[4], [0, -1, 0], atol=1e-12)


@pytest.mark.slow  # ~2–4 min on 2 cores: 3D, ~6k particles, 2100 steps
def test_3d_wheel_settles_on_its_load_symmetrically():
    """A small 3D wheel (r 0.2 m, b 0.1 m, 300 N) settling for 0.25 s on the 20 % clay: no
    failure flag; no lateral force beyond rounding grown by the contact (the full-width scene
    is symmetric about the mid-plane only to rounding, which the contact switches amplify:
    measured |Fy| from 1e-8 N to 0.8 N, 0.26 % of W; bound 1 % of W); the soil carries the
    load (mean vertical contact force over the last 10 of 30 frames within 10 % of W: the
    wheel lands after ~0.1 s and bounces, and over a 0.15 s settling that mean was 10.5 %
    short, measured); the wheel sinks in."""
    soil = sph.SPH_SOILS["clay-w20"]
    load = 300.0
    sc = sph.wheel_test_3d(soil, radius=0.2, width=0.1, load=load, spacing=0.02, travel=0.0,
                           depth=0.12, breadth=0.2, settle=0.25)
    _, series = sph.run(sc, sc.meta["settle"], frames=30)
    force = np.asarray(series["force"])
    assert np.all(np.abs(force[:, 1]) < 0.01 * load), force[:, 1]
    assert abs(force[-10:, 2].mean() / load - 1.0) < 0.10, force[:, 2]
    sinkage = sc.meta["surface"] + 0.2 - float(series["centre"][-1, 2])
    assert 0.0 < sinkage < 0.1


def _twins(**kw):
    """A tiny 3D wheel scene, full width and its half-width twin against the symmetry plane,
    and the full scene's index of each half-scene soil particle (same initial position)."""
    soil = sph.SPH_SOILS["clay-w20"]
    full = sph.wheel_test_3d(soil, symmetry=False, **kw)
    half = sph.wheel_test_3d(soil, symmetry=True, **kw)
    key = {tuple(k): i for i, k in enumerate(np.round(
        np.asarray(full.state.x[:full.cfg.n_soil]) / 1e-3).astype(int))}
    twin = np.array([key[tuple(k)] for k in np.round(
        np.asarray(half.state.x[:half.cfg.n_soil]) / 1e-3).astype(int)])
    return full, half, twin


@pytest.mark.parametrize("side_walls", list(sph.SideWalls))
def test_half_width_scene_steps_as_its_full_width_twin(side_walls):
    """The symmetry plane (mirror images of every particle in the sums, free slip): a tiny
    wheel pressed into the soil and spun up, 300 steps; each half-scene particle follows its
    full-scene twin to rounding (position, velocity, stress), and the wheel's force and
    moment, reported for the whole wheel, are the full scene's. A wrong mirror sign of a
    shear stress or of v_y, or a missing doubling, fails it. With free-slip side walls the
    full scene has mirror planes at y = ±B and its half y = 0 and B (other image indices)."""
    kw = dict(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0, depth=0.06,
              breadth=0.14, settle=0.0, ramp=0.005, side_walls=side_walls)
    full, half, twin = _twins(**kw)
    assert half.cfg.n_soil * 2 == full.cfg.n_soil
    out = []
    for sc in (full, half):   # the wheel starts 0.2 mm into the soil's particle surface
        body = dataclasses.replace(sc.state.body, centre=sc.state.body.centre
                                   - jnp.array([0.0, 0.0, 0.0102]))
        state = dataclasses.replace(sc.state, body=body)
        out.append(_solver.advance(state, sc.soil, sc.cfg, 300))
    sf, sh = out
    assert int(sf.flags) == 0 and int(sh.flags) == 0
    ns = half.cfg.n_soil
    for name, scale in (("x", 1.0), ("v", None), ("sigma", None)):
        a = np.asarray(getattr(sh, name)[:ns])
        b = np.asarray(getattr(sf, name)[:full.cfg.n_soil])[twin]
        scale = np.abs(b).max() if scale is None else scale
        assert np.abs(a - b).max() < 1e-8 * scale, name
    f_full, f_half = np.asarray(sf.body.force), np.asarray(sh.body.force)
    assert f_full[2] > 0.2 * kw["load"] and f_full[0] != 0.0        # in contact, rolling
    np.testing.assert_allclose(f_half, f_full, rtol=1e-8, atol=1e-8 * f_full[2])
    assert float(sh.body.moment) == pytest.approx(float(sf.body.moment), rel=1e-8)


@pytest.mark.slow  # ~3–5 min on 2 cores: 3D, ~6k + 3k particles, 2800 steps each
def test_half_width_wheel_run_agrees_with_full_width_within_2_percent():
    """A small driven wheel (r 0.2 m, b 0.1 m, 300 N, slip 0.2) in 3D, full width and its
    half-width twin: sinkage, drawbar pull and torque averaged over the last third of the
    drive agree within 2 % (of W for the pull, which crosses zero). The two runs differ by
    rounding, which the contact's stick–slip amplifies frame by frame, so the means are over
    12 frames of frame-mean forces (`mean_force`, `mean_moment`: the frames' last steps
    scattered the torque by ±50 %, 9–34 N·m, and left the two means 4.9 % apart)."""
    load = 300.0
    kw = dict(radius=0.2, width=0.1, load=load, slip=0.2, speed=0.5, spacing=0.02,
              travel=0.05, depth=0.12, breadth=0.18, settle=0.05, ramp=0.05)
    full, half, _ = _twins(**kw)
    res = []
    for sc in (full, half):
        _, series = sph.run(sc, sc.meta["duration"], frames=36)
        last = slice(-12, None)
        res.append((sc.meta["surface"] + kw["radius"] - np.asarray(series["centre"])[last, 2],
                    np.asarray(series["mean_force"])[last, 0],
                    np.asarray(series["mean_moment"])[last]))
    (z_f, dp_f, t_f), (z_h, dp_h, t_h) = res
    assert z_f.mean() > 0.0 and t_f.mean() > 0.0
    assert abs(z_h.mean() / z_f.mean() - 1.0) < 0.02
    assert abs(dp_h.mean() - dp_f.mean()) < 0.02 * load
    assert abs(t_h.mean() / t_f.mean() - 1.0) < 0.02, (t_h.mean(), t_f.mean())


def test_free_slip_side_wall_keeps_a_bin_spanning_wheel_in_plane_strain():
    """A wheel wider than the bin (its flat sides outside) between the symmetry plane and a
    free-slip side wall is a plane-strain problem: after 300 steps of pressing in and spin-up
    no particle moves across (v_y and the shear stresses σxy, σyz zero to rounding) and every
    row y = const carries the same fields. Rough dummy walls hold the soil back: the same
    scene with them moves across at 50 % of the largest speed (measured), so it fails there."""
    soil = sph.SPH_SOILS["clay-w20"]
    sc = sph.wheel_test_3d(soil, radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0,
                           depth=0.06, breadth=0.08, settle=0.0, ramp=0.005, symmetry=True,
                           side_walls=sph.SideWalls.FREE_SLIP)
    cfg = dataclasses.replace(sc.cfg, body=_solver.RigidWheel(0.1, 1.0))
    body = dataclasses.replace(sc.state.body, centre=sc.state.body.centre
                               - jnp.array([0.0, 0.0, 0.0102]))
    out = _solver.advance(dataclasses.replace(sc.state, body=body), sc.soil, cfg, 300)
    assert int(out.flags) == 0
    ns = cfg.n_soil
    x0 = np.asarray(sc.state.x[:ns])
    v, s = np.asarray(out.v[:ns]), np.asarray(out.sigma[:ns])
    assert float(out.body.force[2]) > 0.5 * 60.0 and np.abs(v).max() > 1e-2   # it moved
    assert np.abs(v[:, 1]).max() < 1e-12 * np.abs(v).max()
    assert np.abs(s[:, [3, 5]]).max() < 1e-12 * np.abs(s).max()
    rows = [np.flatnonzero(np.isclose(x0[:, 1], y)) for y in np.unique(np.round(x0[:, 1], 9))]
    assert len(rows) == 4
    rows = [r[np.lexsort((x0[r, 2], x0[r, 0]))] for r in rows]
    for r in rows[1:]:
        np.testing.assert_allclose(s[r], s[rows[0]], rtol=0, atol=1e-12 * np.abs(s).max())
        np.testing.assert_allclose(v[r][:, [0, 2]], v[rows[0]][:, [0, 2]], rtol=0,
                                   atol=1e-12 * np.abs(v).max())


def test_3d_contact_is_the_2d_contact_law_times_the_row_width():
    """Plane-strain equivalence of the wheel–soil contact: particles around the rim of a
    wheel, extruded into a 3D row of width dx (mass ρ dx³ for ρ dx²), feel dx times the 2D
    force per unit width — normal penalty, damping, Coulomb friction and its stick cap — so
    the same contact pressure gives the same penetration in both dims. Solver versions
    before 2026-12-18b took the 2D stiffness E as the 3D particle's (1/dx times too stiff,
    its contact oscillation unresolved in time: √(k/m)·dt ≈ 1): that fails here."""
    soil = sph.SPH_SOILS["clay-w20"]
    dx, radius = 0.02, 0.1
    sc2 = sph.wheel_test(soil, radius=radius, spacing=dx, travel=0.02, depth=0.06)
    sc3 = sph.wheel_test_3d(soil, radius=radius, width=0.06, spacing=dx, travel=0.02,
                            depth=0.06, breadth=0.14)
    cfg2 = dataclasses.replace(sc2.cfg, dt=sc3.cfg.dt)
    cfg3 = dataclasses.replace(sc3.cfg, body=_solver.RigidWheel(radius, 1.0))
    rng = np.random.default_rng(3)
    n = 40
    ang = rng.uniform(-0.6 * np.pi, 0.6 * np.pi, n) - 0.5 * np.pi   # around the lower rim
    dist = radius + 0.5 * dx - rng.uniform(-1e-3, 2e-3, n)          # some not touching
    xz = np.stack([dist * np.cos(ang), dist * np.sin(ang)], 1)
    v = rng.normal(0.0, 0.05, (n, 2))
    acc = rng.normal(0.0, 5.0, (n, 2))
    rho = float(soil.density)
    active = jnp.asarray(np.arange(n) % 7 != 0)

    def body(sc, dim):
        centre = np.zeros(dim)
        vel = np.zeros(dim)
        vel[0] = 0.3
        return dataclasses.replace(sc.state.body, centre=jnp.asarray(centre),
                                   velocity=jnp.asarray(vel), omega=jnp.asarray(4.0))

    f2, fb2, m2 = _solver._contact(jnp.asarray(xz), jnp.asarray(v), jnp.full(n, rho * dx**2),
                                   body(sc2, 2), sc2.soil, cfg2, active, jnp.asarray(acc))
    lift = lambda a: np.stack([a[:, 0], np.full(n, 0.5 * dx), a[:, 1]], 1)  # noqa: E731
    lift0 = lambda a: np.stack([a[:, 0], np.zeros(n), a[:, 1]], 1)  # noqa: E731
    f3, fb3, m3 = _solver._contact(jnp.asarray(lift(xz)), jnp.asarray(lift0(v)),
                                   jnp.full(n, rho * dx**3), body(sc3, 3), sc3.soil, cfg3,
                                   active, jnp.asarray(lift0(acc)))
    f2, f3 = np.asarray(f2), np.asarray(f3)
    touching = np.abs(f2).sum(1) > 0
    assert 10 <= touching.sum() < n                  # contacts and misses both sampled
    assert np.any(np.abs(f2[:, 0]) > 0.5 * 0.4 * np.abs(f2).max())   # friction is loaded
    np.testing.assert_allclose(f3[:, [0, 2]], dx * f2, rtol=1e-12, atol=1e-12 * np.abs(f2).max())
    np.testing.assert_allclose(f3[:, 1], 0.0, atol=1e-12 * np.abs(f2).max())
    np.testing.assert_allclose(np.asarray(fb3)[[0, 2]], dx * np.asarray(fb2), rtol=1e-12)
    np.testing.assert_allclose(float(m3), dx * float(m2), rtol=1e-12)


def test_rut_cross_section_reads_a_known_rut_and_berm():
    """A lattice surface (dx 1 cm, level 0.30 m) with a 4 cm rut over |y| < 6 cm and a 2 cm
    berm over 8 cm < |y| < 12 cm, laid down behind a wheel at x = 1.5 m (r 0.4 m): the
    cross-section reads the rut on the mid-plane and the berm, band by band; nothing is read
    behind `x_from`."""
    dx, level, r = 0.01, 0.30, 0.4
    gx, gy = np.meshgrid(np.arange(0.005, 1.5, dx), np.arange(0.005, 0.2, dx), indexing="ij")
    top = np.where(gy < 0.06, level - 0.04, np.where((gy > 0.08) & (gy < 0.12), level + 0.02,
                                                      level))
    cols = [np.stack([gx.ravel(), gy.ravel(), z], 1)
            for z in (top.ravel() - 0.5 * dx, top.ravel() - 1.5 * dx)]   # two rows deep
    pts = np.concatenate(cols)
    out = sph.rut_cross_section(pts, (1.5, 0.0, level + r), r, level, dx)
    assert out["rut_depth_m"] == pytest.approx(0.04, abs=1e-9)
    assert out["berm_height_m"] == pytest.approx(0.02, abs=1e-9)
    y = out["y_m"]
    np.testing.assert_allclose(out["height_m"], np.where(
        y < 0.06, level - 0.04, np.where((y > 0.08) & (y < 0.12), level + 0.02, level)),
        atol=1e-9)
    behind = sph.rut_cross_section(pts, (1.5, 0.0, level + r), r, level, dx, x_from=1.2)
    assert np.isnan(behind["rut_depth_m"])


@pytest.mark.parametrize("side_walls", list(sph.SideWalls))
@pytest.mark.parametrize("block", [0, 37])
def test_3d_neighbour_list_with_mirror_images_matches_brute_force(side_walls, block):
    """The 3D cell list against the brute-force distances, with the symmetry plane (and
    free-slip side wall y = B): each particle's neighbours are the particles and the mirror
    images (x, −y, z) (indices N + j; across the wall (x, 2B − y, z), indices 2N + j) within
    the cutoff, each once, compacted; images far beyond a plane are no candidates; a too
    small run capacity is flagged. The same with the search in blocks of query particles
    (`Config.neighbour_block`, here 37: blocks that divide no count)."""
    sc = sph.geostatic_bin_3d(sph.SPH_SOILS["clay-w20"], length=0.08, breadth=0.1, depth=0.06,
                              spacing=0.01, symmetry=True, side_walls=side_walls)
    cfg = dataclasses.replace(sc.cfg, neighbour_block=block)
    assert block == 0 or (cfg.n > 4 * block and cfg.n % block)
    rng = np.random.default_rng(4)
    x = np.asarray(sc.state.x) + rng.uniform(-0.3, 0.3, size=sc.state.x.shape) * cfg.spacing
    x[:, 1] = np.abs(x[:, 1])
    nbr, overflow = sph.build_neighbours(jnp.asarray(x), cfg)
    nbr = np.asarray(nbr)
    assert not bool(overflow)
    n = len(x)
    assert cfg.mirrors == ((0.0,) if side_walls is sph.SideWalls.DUMMY else (0.0, 0.05))
    images = np.concatenate([x] + [x * np.array([1.0, -1.0, 1.0]) + np.array([0, 2 * p, 0])
                                   for p in cfg.mirrors])
    d2 = ((x[:, None] - images[None]) ** 2).sum(-1)
    mirrored = np.zeros(len(cfg.mirrors), int)
    for i in range(n):
        truth = set(np.flatnonzero((d2[i] <= cfg.cutoff**2) & (np.arange(len(images)) != i)))
        got = nbr[i][nbr[i] < len(images)]
        assert len(got) == len(set(got)) and set(got) == truth
        assert (nbr[i][len(truth):] == cfg.n_table).all()
        for k in range(len(cfg.mirrors)):
            mirrored[k] += int(((got >= (k + 1) * n) & (got < (k + 2) * n)).sum())
    assert np.all(mirrored > n)                # each plane's neighbours are in the lists
    small = dataclasses.replace(cfg, cell_capacity=20)
    assert bool(sph.build_neighbours(jnp.asarray(x), small)[1])


def test_steady_state_needs_the_pull_and_the_heap_to_settle_too():
    """`steady_state`: a run whose sinkage rule holds is steady only if the drawbar pull's
    trend stays within 2 % of W per metre and the heap ahead gathers at most 5 % of the swept
    section per metre; each limit is checked on either side; too few snapshots leave the
    sinkage rule's verdict."""
    x = np.linspace(1.0, 1.4, 9)
    load, swept = 7000.0, 0.04 * 0.285
    flat_pull, flat_heap = np.full_like(x, 500.0), np.full_like(x, 2e-3)
    out = sph.steady_state(True, x, flat_pull, x, flat_heap, load, swept)
    assert out["steady"] and abs(out["pull_trend_W_per_m"]) < 1e-12
    for rate, steady in ((0.019, True), (0.021, False), (-0.021, False)):
        res = sph.steady_state(True, x, flat_pull + rate * load * x, x, flat_heap, load, swept)
        assert res["pull_trend_W_per_m"] == pytest.approx(rate, rel=1e-9)
        assert res["steady"] is steady
    for share, steady in ((0.049, True), (0.051, False)):
        res = sph.steady_state(True, x, flat_pull, x, flat_heap + share * swept * x, load,
                               swept)
        assert res["heap_growth_ratio"] == pytest.approx(share, rel=1e-9)
        assert res["steady"] is steady
    assert not sph.steady_state(False, x, flat_pull, x, flat_heap, load, swept)["steady"]
    few = sph.steady_state(True, x[:2], flat_pull[:2], x[:2], flat_heap[:2], load, swept)
    assert few["steady"] and np.isnan(few["heap_growth_ratio"])
    assert np.isnan(few["pull_trend_se_W_per_m"])


def test_pull_trend_standard_error_is_the_least_squares_one():
    """The pull trend's standard error is that of the least-squares slope (NumPy's polyfit
    covariance, scaled by the residuals, as an independent route), zero for an exact line."""
    x = np.linspace(1.0, 1.25, 8)
    load, swept = 7000.0, 0.04 * 0.285
    pull = 50.0 + 300.0 * x + 80.0 * np.sin(37.0 * x)          # scatter of tens of N
    heap = np.full_like(x, 2e-3)
    res = sph.steady_state(True, x, pull, x, heap, load, swept)
    coef, cov = np.polyfit(x, pull, 1, cov="unscaled")
    resid = pull - np.polyval(coef, x)
    se = np.sqrt(cov[0, 0] * (resid @ resid) / (len(x) - 2)) / load
    assert res["pull_trend_W_per_m"] == pytest.approx(coef[0] / load, rel=1e-9)
    assert res["pull_trend_se_W_per_m"] == pytest.approx(se, rel=1e-9)
    assert se > 0.01
    line = sph.steady_state(True, x, 50.0 + 300.0 * x, x, heap, load, swept)
    assert line["pull_trend_se_W_per_m"] < 1e-9
    # the heap's growth: the same estimate on the heap volume over the swept section
    heap = 2e-3 + 1e-3 * x + 2e-4 * np.cos(29.0 * x)
    res = sph.steady_state(True, x, pull, x, heap, load, swept)
    coef, cov = np.polyfit(x, heap, 1, cov="unscaled")
    resid = heap - np.polyval(coef, x)
    se = np.sqrt(cov[0, 0] * (resid @ resid) / (len(x) - 2)) / swept
    assert res["heap_growth_ratio"] == pytest.approx(coef[0] / swept, rel=1e-9)
    assert res["heap_growth_se"] == pytest.approx(se, rel=1e-9) and se > 0.01


def test_mean_standard_error_matches_the_scatter_of_means_of_ar1_series():
    """`mean_standard_error` against the scatter it estimates: over 4000 independent AR(1)
    series (ρ = 0, 0.5, 0.8; 40 samples, the length of a steady window of the 3D plan), the
    mean estimate is within 10 % of the standard deviation of the series' means, which for
    ρ = 0.8 is 2.8× the naive s/√n (that naive figure would fail the check, and so would the
    AR(1) factor with the uncorrected sample ρ: 21 % low); a constant series has 0, fewer
    than 3 samples NaN."""
    rng = np.random.default_rng(7)
    n, m = 40, 4000
    for rho in (0.0, 0.5, 0.8):
        e = rng.normal(size=(m, n + 200))
        y = np.zeros_like(e)
        for k in range(1, e.shape[1]):
            y[:, k] = rho * y[:, k - 1] + e[:, k]
        y = 3.0 + y[:, 200:]                           # stationary: burn-in dropped
        truth = y.mean(axis=1).std()
        est = np.array([sph.mean_standard_error(row) for row in y])
        assert est.mean() == pytest.approx(truth, rel=0.1), rho
        naive = (y.std(axis=1, ddof=1) / np.sqrt(n)).mean()
        if rho == 0.8:
            assert truth > 2.0 * naive
    assert sph.mean_standard_error(np.full(10, 2.0)) == 0.0
    assert np.isnan(sph.mean_standard_error([1.0, 2.0, np.nan]))


def test_wheel_run_fits_the_pull_trend_over_the_averaging_window():
    """`WheelRun.steadiness`: the pull trend is fitted over the frames the steady means
    average (from `steady_from_s` on), not over the whole run nor only the kept snapshots: a
    pull that falls through the spin-up and then holds at 400 N ± a ripple has no trend over
    the window, though the whole run's is steep and the last 3 snapshots' is the ripple's.
    Synthetic 2D run: flat soil, no heap."""
    load, radius, width, dx = 7000.0, 0.4154, 0.285, 0.02
    t = np.linspace(0.0, 2.0, 41)
    x = 0.5 + 0.5 * np.maximum(t - 0.3, 0.0)
    settle = t < 0.8
    pull = np.where(settle, 2000.0 - 2000.0 * t, 400.0 + 30.0 * np.sin(40.0 * t))
    grid = np.stack(np.meshgrid(np.arange(0.0, 3.0, dx), np.arange(0.0, 0.3, dx)),
                    -1).reshape(-1, 2) + 0.5 * dx
    snaps = [{"positions": grid, "stress": np.zeros((len(grid), 4)),
              "contact_force": np.zeros((len(grid), 2)),
              "wheel_centre": np.array([xc, 0.3 + radius - 0.05]), "t": tc}
             for tc, xc in zip(t[-3:], x[-3:])]
    series = {"t": t, "x": x, "sinkage": np.full_like(t, 0.05), "drawbar_pull": pull,
              "vertical_force": np.full_like(t, load), "torque": np.full_like(t, 900.0),
              "omega": np.ones_like(t)}
    params = {"load": load, "width": width, "depth": 0.3, "dim": 2, "ramp": 0.15}
    summary = {"sinkage_m": 0.05, "steady_from_s": float(t[16])}
    run = sph.WheelRun(summary, series, snaps, params, radius, dx)
    res = run.steadiness(True)
    window = slice(16, None)
    want = np.polyfit(x[window], pull[window], 1)[0] / load
    assert res["pull_trend_W_per_m"] == pytest.approx(want, rel=1e-9)
    assert abs(res["pull_trend_W_per_m"]) < 0.02 and res["steady"]
    assert abs(np.polyfit(x, pull, 1)[0] / load) > 0.1                       # the whole run
    assert abs(np.polyfit(x[-3:], pull[-3:], 1)[0] / load) > 0.02            # the snapshots
    assert res["heap_growth_ratio"] == pytest.approx(0.0, abs=1e-12)
    # the steady means' standard errors come from the same window (the spin-up's fall would
    # read as a scatter of hundreds of N): the ripple's 30 N amplitude over 25 frames
    se = run.uncertainty()
    assert se["drawbar_pull_se_N"] == pytest.approx(sph.mean_standard_error(pull[window]))
    assert 0.5 < se["drawbar_pull_se_N"] < 30.0 < sph.mean_standard_error(pull)
    assert se["sinkage_se_m"] < 1e-12 and se["torque_se_Nm"] < 1e-9


@pytest.mark.slow  # ~2 min on 2 cores: 3D, 5 rollouts of ~1300 steps (one in forward mode)
def test_3d_wheel_sinkage_jvp_matches_finite_differences():
    """Forward-mode derivative of the sinkage through a short 3D wheel window (half bin
    against the symmetry plane: settling, ω ramp and a few cm of drive; neighbour rebuilds,
    contact, the Kt cone) w.r.t. c and φ: finite and within 2 % of central differences at a
    step of 1e-4 of the value (the 2D twin in tests/test_sph.py explains the step). Measured
    at solver 2026-12-18b (ad hoc, not a repo script): 1e-4 (c) and 4e-4 (φ) apart, the
    differences converging with the step (1e-3, 1e-4, 1e-5 of the value). Before it (3D
    contact k = E, unresolved in time) the tangent parted from the differences at the first
    rim contacts: a particle bounced off the rim within one step and the jvp of its velocity
    jumped 30-fold there (benchmarks/results/jvp3d.md)."""
    soil = sph.SPH_SOILS["clay-w20"]
    sc = sph.wheel_test_3d(soil, radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.02,
                           depth=0.06, breadth=0.14, settle=0.03, ramp=0.02, symmetry=True)

    def sinkage(value, name):
        state, _ = sph.run(sc, sc.meta["duration"], frames=2,
                           soil=sc.soil.replace(**{name: value}))
        return sc.meta["surface"] - (state.body.centre[2] - sc.meta["radius"])

    for name in ("c", "phi"):
        x0 = float(getattr(soil, name))
        _, tangent = jax.jvp(lambda v: sinkage(v, name), (jnp.asarray(x0),), (jnp.asarray(1.0),))
        h = 1e-4 * x0
        fd = (float(sinkage(x0 + h, name)) - float(sinkage(x0 - h, name))) / (2 * h)
        assert np.isfinite(float(tangent)) and fd != 0.0
        assert abs(float(tangent) - fd) <= 0.02 * abs(fd), (name, float(tangent), fd)


def test_frame_mean_force_is_the_mean_of_the_steps_forces():
    """The series' `mean_force` / `mean_moment` (the body's impulses over a frame) against the
    mean of the force and moment of every step, stepped one at a time here (neighbours
    rebuilt every `rebuild_every` steps as `advance` does): a tiny driven 3D wheel, two
    frames of 40 steps each. An impulse not zeroed between frames, a missing dt, or a mean
    over the wrong duration fails it; the frame's last-step force is not the mean (the
    contact scatters step to step)."""
    _, half, _ = _twins(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0,
                        depth=0.06, breadth=0.14, settle=0.0, ramp=0.005)
    body = dataclasses.replace(half.state.body,
                               centre=half.state.body.centre - jnp.array([0.0, 0.0, 0.0102]))
    scene = dataclasses.replace(half, state=dataclasses.replace(half.state, body=body))
    cfg = scene.cfg
    steps = 2 * cfg.rebuild_every
    _, series = sph.run(scene, 2 * steps * cfg.dt, frames=2)
    one = jax.jit(lambda s: _solver.step(s, scene.soil, cfg))
    state, forces, moments = scene.state, [], []
    for k in range(2 * steps):
        if k % cfg.rebuild_every == 0:
            state = _solver._rebuild(state, cfg)
        state = one(state)
        forces.append(np.asarray(state.body.force))
        moments.append(float(state.body.moment))
    forces, moments = np.array(forces), np.array(moments)
    for f in range(2):
        frame = slice(f * steps, (f + 1) * steps)
        want = forces[frame].mean(axis=0)
        np.testing.assert_allclose(np.asarray(series["mean_force"])[f], want,
                                   rtol=1e-9, atol=1e-9 * abs(want[2]))
        assert float(series["mean_moment"][f]) == pytest.approx(moments[frame].mean(),
                                                                rel=1e-9)
        np.testing.assert_allclose(np.asarray(series["force"])[f], forces[frame][-1],
                                   rtol=1e-9, atol=1e-9 * abs(want[2]))
    assert abs(forces[steps:, 2].std()) > 1e-3 * abs(forces[steps:, 2].mean())


def test_adaptive_rebuild_keeps_every_pair_within_the_support_and_skips_rebuilds():
    """`Config.adaptive_rebuild`: a tiny 3D wheel pressed into the soil and spun up, checked
    every 5 steps (`_rebuild_if_stale`). Before every step, every particle pair (and mirror
    image) within the kernel's support 2h is in the list (brute force), so the forces are the
    full sums; the list is rebuilt at some checks and skipped at most; the state after 300
    steps is the fixed schedule's (rebuilt every step) to rounding. A missing reach term or a
    wrong threshold lets a pair slip out of the list and fails it."""
    _, half, _ = _twins(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0,
                        depth=0.06, breadth=0.14, settle=0.0, ramp=0.005)
    body = dataclasses.replace(half.state.body,
                               centre=half.state.body.centre - jnp.array([0.0, 0.0, 0.0102]))
    state0 = dataclasses.replace(half.state, body=body)
    # a thin skin (0.05 dx: half of it 0.5 mm) so that the list goes stale in 300 steps
    cfg = dataclasses.replace(half.cfg, adaptive_rebuild=True, rebuild_every=5, skin=0.05)
    one = jax.jit(lambda s: _solver.step(s, half.soil, cfg))
    check = jax.jit(lambda s: _solver._rebuild_if_stale(s, cfg))
    support = 2.0 * cfg.h
    state, rebuilds, checks = state0, 0, 0
    for k in range(300):
        if k % cfg.rebuild_every == 0:
            new = check(state)
            checks += 1
            rebuilds += int(not np.array_equal(np.asarray(new.x_ref), np.asarray(state.x_ref)))
            state = new
        x = np.asarray(state.x)
        images = np.concatenate([x] + [x * np.array([1.0, -1.0, 1.0]) + np.array([0, 2 * p, 0])
                                       for p in cfg.mirrors])
        nbr = np.asarray(state.nbr)[: cfg.n_soil]
        d2 = ((x[: cfg.n_soil, None] - images[None]) ** 2).sum(-1)
        need = (d2 < support**2) & (np.arange(len(images))[None] != np.arange(cfg.n_soil)[:, None])
        listed = np.zeros_like(need)
        rows = np.repeat(np.arange(cfg.n_soil), nbr.shape[1])
        keep = nbr.reshape(-1) < len(images)
        listed[rows[keep], nbr.reshape(-1)[keep]] = True
        assert not (need & ~listed).any(), (k, np.argwhere(need & ~listed)[:5])
        state = one(state)
    assert int(state.flags) == 0
    assert 2 <= rebuilds < checks / 2, (rebuilds, checks)
    every = dataclasses.replace(cfg, adaptive_rebuild=False, rebuild_every=1)
    ref = _solver.advance(state0, half.soil, every, 300)
    np.testing.assert_allclose(np.asarray(state.x), np.asarray(ref.x), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(state.body.force), np.asarray(ref.body.force),
                               rtol=1e-6)


def test_wall_rows_list_their_soil_neighbours_only_and_step_the_same():
    """`Config.wall_capacity` (`sph.wall_capacity`, off by default): the wall rows list
    exactly the soil entries (particles and images) of the full list, in its order, in the
    first `wall_capacity` columns; the soil rows are unchanged; a wheel pressed in and spun
    for 200 steps moves as with full wall lists, to rounding (the walls' stress reads the soil
    only). Too small a wall capacity is flagged. The soil-only lists are searched in blocks
    of query particles (`Config.neighbour_block` 29), the full ones all at once."""
    _, half, _ = _twins(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0,
                        depth=0.06, breadth=0.14, settle=0.0, ramp=0.005)
    full_cfg = dataclasses.replace(half.cfg, neighbour_block=0)
    assert full_cfg.wall_capacity == 0
    cfg = dataclasses.replace(full_cfg, wall_capacity=sph.wall_capacity(), neighbour_block=29)
    assert cfg.n > 4 * 29 and cfg.n % 29
    assert cfg.wall_capacity < cfg.capacity
    ns, n = cfg.n_soil, cfg.n
    nbr, overflow = map(np.asarray, sph.build_neighbours(half.state.x, cfg))
    full, _ = map(np.asarray, sph.build_neighbours(half.state.x, full_cfg))
    assert not overflow
    np.testing.assert_array_equal(nbr[:ns], full[:ns])
    source = np.where(full >= cfg.n_table, n, full % n)
    soil_entries = 0
    for i in range(ns, n):
        want = full[i][source[i] < ns]
        soil_entries += len(want)
        np.testing.assert_array_equal(nbr[i][: len(want)], want)
        assert (nbr[i][len(want):] == cfg.n_table).all()
    assert soil_entries > 3 * (n - ns)     # the walls do read the soil
    body = dataclasses.replace(half.state.body,
                               centre=half.state.body.centre - jnp.array([0.0, 0.0, 0.0102]))
    state = dataclasses.replace(half.state, body=body)
    a = _solver.advance(state, half.soil, cfg, 200)
    b = _solver.advance(state, half.soil, full_cfg, 200)
    assert int(a.flags) == 0
    np.testing.assert_allclose(np.asarray(a.x), np.asarray(b.x), rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(a.sigma), np.asarray(b.sigma), rtol=0,
                               atol=1e-7 * float(jnp.abs(b.sigma).max()))
    small = dataclasses.replace(cfg, wall_capacity=10)
    assert bool(sph.build_neighbours(half.state.x, small)[1])


def test_row_blocks_step_as_all_rows_at_once_and_carry_the_tangent():
    """`Config.row_block` (the 3D passes over the neighbour lists in blocks of rows, the last
    block padded, the wall rows after the soil's): a wheel pressed in and spun for 200 steps
    in blocks that divide neither the soil nor the wall rows moves as with all rows at once,
    to rounding, and the forward-mode tangent of the positions w.r.t. Young's modulus
    through 40 blocked steps is the unblocked one."""
    _, half, _ = _twins(radius=0.1, width=0.06, load=60.0, spacing=0.02, travel=0.0,
                        depth=0.06, breadth=0.14, settle=0.0, ramp=0.005)
    block = 64
    whole = dataclasses.replace(half.cfg, row_block=0)
    blocked = dataclasses.replace(half.cfg, row_block=block)
    ns, nw = whole.n_soil, whole.n_wall
    assert ns > 2 * block and ns % block and nw > 2 * block and nw % block
    body = dataclasses.replace(half.state.body,
                               centre=half.state.body.centre - jnp.array([0.0, 0.0, 0.0102]))
    state = dataclasses.replace(half.state, body=body)
    a = _solver.advance(state, half.soil, blocked, 200)
    b = _solver.advance(state, half.soil, whole, 200)
    assert int(a.flags) == 0 and float(jnp.abs(b.body.force[2])) > 10.0   # in contact
    np.testing.assert_allclose(np.asarray(a.x), np.asarray(b.x), rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(a.sigma), np.asarray(b.sigma), rtol=0,
                               atol=1e-9 * float(jnp.abs(b.sigma).max()))
    np.testing.assert_allclose(np.asarray(a.body.force), np.asarray(b.body.force), rtol=1e-9)

    def final_x(young, cfg):
        return _solver.advance(state, half.soil.replace(E=young), cfg, 40).x

    e0 = jnp.asarray(float(half.soil.E))
    _, ta = jax.jvp(lambda e: final_x(e, blocked), (e0,), (jnp.asarray(1.0),))
    _, tb = jax.jvp(lambda e: final_x(e, whole), (e0,), (jnp.asarray(1.0),))
    assert float(jnp.abs(tb).max()) > 0.0
    np.testing.assert_allclose(np.asarray(ta), np.asarray(tb), rtol=0,
                               atol=1e-9 * float(jnp.abs(tb).max()))


def test_3d_steady_window_sees_through_the_sinkage_swing_but_not_a_creep():
    """`steady_means(dim=3)` smooths the sinkage over `STEADY_SMOOTH_TRAVEL[3]` and needs
    windows of `STEADY_MIN_TRAVEL[3]`: a synthetic 3D series (frames every 25 mm, a transient
    over the first 0.5 m, then a ±1.5 mm swing with a 0.5 m period, as measured in
    benchmarks/results/wheel3d_travel.md) is steady from the transient's end under the 3D
    rule but only over a last flank under the 2D smoothing; a creep of 3 % of the travel on top
    of the same swing is not steady under either."""
    from diffterra.sph import _results

    x = np.arange(0.0, 1.5001, 0.025)
    t = x / 0.222
    transient = 0.065 * (1.0 - np.exp(-x / 0.12))
    swing = 0.0015 * np.sin(2 * np.pi * x / 0.5)
    zeros = np.zeros_like(x)

    def window(z, dim):
        ws = {"t": t, "x": x, "sinkage": z, "drawbar_pull": zeros, "torque": zeros,
              "vertical_force": zeros}
        _, steady, t0 = _results.steady_means(ws, 0.0, dim)
        return steady, x[-1] - float(np.interp(t0, t, x))

    steady3, span3 = window(transient + swing, 3)
    steady2, span2 = window(transient + swing, 2)
    assert steady3 and 0.8 <= span3 <= 1.1, span3
    assert span2 < 0.3, span2
    creep = transient + swing + 0.03 * x
    assert not window(creep, 3)[0] and not window(creep, 2)[0]
