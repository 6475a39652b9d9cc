"""SPH clay solver: kernel, constitutive return, neighbour list, geostatic column, failure
reporting, forward-mode derivatives (fast); column collapse, plate and wheel (slow)."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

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
                                           r"left the domain|half the skin)"):
        sph.run(bad, 400 * bad.cfg.dt, frames=40)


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
