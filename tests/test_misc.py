"""Slip ratio (eq. 2), quadrature convergence, sweeps with sharding, plots and the CLI."""

import os
import subprocess
import sys
import textwrap
import warnings

import jax
import matplotlib
import numpy as np
import pytest

import diffterra as dt
import diffterra.presets as P
from diffterra._validation import scipy_reference as ref

matplotlib.use("Agg")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_slip_ratio_branches_and_gradients():
    r = 0.4
    assert float(dt.slip_ratio(10.0, 3.0, r)) == pytest.approx((4.0 - 3.0) / 4.0)  # drive
    assert float(dt.slip_ratio(5.0, 3.0, r)) == pytest.approx((2.0 - 3.0) / 3.0)  # skid
    assert float(dt.slip_ratio(0.0, 3.0, r)) == pytest.approx(-1.0)  # locked wheel
    assert float(dt.slip_ratio(2.0, 0.0, r)) == pytest.approx(1.0)  # spinning in place
    assert float(dt.slip_ratio(0.0, 0.0, r)) == 0.0  # at rest
    # continuous through s = 0 (rω = v) and finite gradients everywhere, rest included
    eps = 1e-9
    assert abs(float(dt.slip_ratio(7.5 + eps, 3.0, r)) - float(dt.slip_ratio(7.5 - eps, 3.0, r))
               ) < 1e-9
    for omega, v in ((0.0, 0.0), (7.5, 3.0), (0.0, 1.0), (1.0, 0.0), (1e-12, 1e-12)):
        g = jax.grad(lambda w, u: dt.slip_ratio(w, u, r), argnums=(0, 1))(omega, v)
        assert all(np.isfinite(float(x)) for x in g)
    # gradient against central differences in both branches
    for omega, v in ((10.0, 3.0), (5.0, 3.0)):
        g = jax.grad(lambda w: dt.slip_ratio(w, v, r))(omega)
        h = 1e-6
        fd = (dt.slip_ratio(omega + h, v, r) - dt.slip_ratio(omega - h, v, r)) / (2 * h)
        assert float(g) == pytest.approx(float(fd), rel=1e-7)


def test_quadrature_converges_and_default_meets_1e10():
    """Error vs node count falls fast; the default rule is ≤ 1e-10 for n in [0.2, 1.6]."""
    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 7000.0)
    cases = [(n, z, s) for n in (0.2, 0.5, 1.0, 1.6) for z, s in ((0.05, 0.2), (0.2, 0.9))]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        refs = np.array([ref.forces(z, s, *ref.params(wheel, P.CLAY_W20, angles)[:4], n,
                                    *ref.params(wheel, P.CLAY_W20, angles)[5:])
                         for n, z, s in cases])
    n = np.array([c[0] for c in cases])
    z = np.array([c[1] for c in cases])
    s = np.array([c[2] for c in cases])
    soil = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, n, P.CLAY_W20.c, P.CLAY_W20.phi,
                   P.CLAY_W20.K)

    def max_err(quadrature):
        f = dt.forces(wheel, soil, angles, z, s, quadrature=quadrature)
        v = np.stack([f.drawbar_pull, f.vertical_force, f.torque], -1)
        return np.max(np.abs(v - refs) / np.abs(refs))

    errs = [max_err(dt.Quadrature(order=k)) for k in (8, 16, 24)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-5
    assert max_err(dt.Quadrature()) <= 1e-10
    assert max_err(dt.FAST_QUADRATURE) <= 1e-8 < max_err(dt.Quadrature(order=8))
    # plain Gauss–Legendre (power 1) converges only algebraically: far worse at equal nodes
    assert max_err(dt.Quadrature(order=24, power=1)) > 100 * errs[2]


def test_float32_rule_is_as_accurate_in_float32_as_the_larger_rules():
    """In float32 the forces' error is rounding, whatever the rule: `FLOAT32_QUADRATURE`
    (order 8) is within 1e-5 relative of an independent float64 quadrature (the inputs'
    rounding to float32 included) and no more than 1.5× the error of the fast or the default
    rule in float32; in float64 it is not (its float64 error is above 1e-8, the fast rule's
    bound)."""
    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 7000.0)
    cases = [(n, z, s) for n in (0.5, 1.0) for z, s in ((0.03, 0.1), (0.06, 0.4), (0.1, 0.8))]
    refs = np.array([ref.forces(z, s, *ref.params(wheel, P.CLAY_W20, angles)[:4], n,
                                *ref.params(wheel, P.CLAY_W20, angles)[5:])
                     for n, z, s in cases])
    f32 = np.float32
    n, z, s = (np.array([c[i] for c in cases], f32) for i in range(3))
    soil = dt.Soil(f32(P.CLAY_W20.kc), f32(P.CLAY_W20.kphi), n, f32(P.CLAY_W20.c),
                   f32(P.CLAY_W20.phi), f32(P.CLAY_W20.K))
    wheel32, angles32 = jax.tree.map(f32, (wheel, angles))

    def err(quadrature, dtype=f32):
        exact = [np.array([c[i] for c in cases]) for i in range(3)]   # not rounded to f32
        args = (wheel32, soil, angles32, z, s) if dtype is f32 else (
            wheel, dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, exact[0], P.CLAY_W20.c,
                           P.CLAY_W20.phi, P.CLAY_W20.K), angles, exact[1], exact[2])
        f = dt.forces(*args, quadrature=quadrature)
        assert f.drawbar_pull.dtype == dtype
        v = np.stack([f.drawbar_pull, f.vertical_force, f.torque], -1).astype(float)
        return np.max(np.abs(v - refs) / np.abs(refs))

    e8 = err(dt.FLOAT32_QUADRATURE)
    assert e8 <= 1e-5
    assert e8 <= 1.5 * min(err(dt.FAST_QUADRATURE), err(dt.DEFAULT_QUADRATURE))
    assert err(dt.FLOAT32_QUADRATURE, np.float64) > 1e-8


def test_sweep_matches_solve():
    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 5000.0)
    soils = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, np.array([0.85, 0.92]), P.CLAY_W20.c,
                    P.CLAY_W20.phi, P.CLAY_W20.K)
    loads, slips = [4000.0, 6000.0, 8000.0], [0.1, 0.3]
    out = dt.sweep(wheel, soils, angles, loads, slips)
    assert out.sinkage.shape == (2, 3, 2)
    one = dt.solve(wheel, dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, 0.85, P.CLAY_W20.c,
                                  P.CLAY_W20.phi, P.CLAY_W20.K), angles, 8000.0, 0.3)
    np.testing.assert_allclose(out.drawbar_pull[0, 2, 1], one.drawbar_pull, rtol=1e-12)
    flat = dt.sweep(wheel, P.CLAY_W20, angles, loads, slips)
    assert flat.sinkage.shape == (3, 2)


def test_sweep_shards_over_two_cpu_devices():
    code = textwrap.dedent("""
        import jax, numpy as np
        jax.config.update("jax_enable_x64", True)
        import diffterra as dt, diffterra.presets as P
        assert len(jax.devices()) == 2
        a = P.paper_angles("clay-w20", 5000.0)
        out = dt.sweep(P.PAPER_WHEEL, P.CLAY_W20, a, [4000.0, 5000.0, 6000.0], [0.1, 0.2, 0.3])
        one = dt.solve(P.PAPER_WHEEL, P.CLAY_W20, a, 6000.0, 0.2)
        assert abs(float(out.sinkage[2, 1]) / float(one.sinkage) - 1) < 1e-12
        assert out.sinkage.sharding.mesh.devices.size == 2
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu")
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]


def test_sweep_bad_sets():
    a = P.paper_angles("clay-w20", 5000.0)
    soils = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, np.array([0.8, 0.9]), np.array([1, 2, 3.0]),
                    P.CLAY_W20.phi, P.CLAY_W20.K)
    with pytest.raises(ValueError, match="different lengths"):
        dt.sweep(P.PAPER_WHEEL, soils, a, [5000.0], [0.2])


def test_plots_show_the_model():
    import diffterra.plot as plot

    wheel, soil, angles = P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0)
    ax = plot.rim_stresses(wheel, soil, angles, load=5000.0, slip=0.2)
    sol = dt.solve(wheel, soil, angles, 5000.0, 0.2)
    theta_deg, sigma_kpa = ax.lines[0].get_data()
    sig, _ = dt.contact_stresses(wheel, soil, angles, sol.sinkage, 0.2, np.radians(theta_deg))
    np.testing.assert_allclose(sigma_kpa, np.asarray(sig) / 1e3, rtol=1e-12)
    marks = sorted(float(line.get_xdata()[0]) for line in ax.lines[2:])
    np.testing.assert_allclose(marks, sorted(np.degrees([sol.theta_r, sol.theta_m,
                                                          sol.theta_f])), rtol=1e-12)
    axes = plot.slip_curves(wheel, soil, angles, load=5000.0, slips=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(),
                               dt.solve(wheel, soil, angles, 5000.0,
                                        np.array([0.1, 0.2, 0.3])).drawbar_pull, rtol=1e-12)


def test_polynomial_half_angle_matches_the_library_sine():
    """The quadrature's sin/cos of d/2 (a polynomial after range reduction, not the library
    sine) against NumPy over several periods, in float64 and float32, and its derivative."""
    import jax.numpy as jnp

    from diffterra._wheel_soil import _half_angle

    d = np.linspace(-30.0, 30.0, 200_001)
    for dtype, tol in ((jnp.float64, 4e-15), (jnp.float32, 2e-6)):
        x = jnp.asarray(d, dtype)
        exact = np.asarray(x, float) / 2   # the argument as that width holds it
        s, c = _half_angle(x)
        np.testing.assert_allclose(np.asarray(s, float), np.sin(exact), rtol=0, atol=tol)
        np.testing.assert_allclose(np.asarray(c, float), np.cos(exact), rtol=0, atol=tol)
    small = np.geomspace(1e-12, 1.5, 2001)   # relative accuracy near the entry point
    s, _ = _half_angle(jnp.asarray(small))
    np.testing.assert_allclose(np.asarray(s), np.sin(small / 2), rtol=2e-15)
    ds = jax.vmap(jax.grad(lambda x: _half_angle(x)[0]))(jnp.asarray(d[::100]))
    np.testing.assert_allclose(np.asarray(ds), 0.5 * np.cos(d[::100] / 2), atol=4e-15)
