"""Public API contract: pytrees, transformations, broadcasting, dtypes, validation, failures."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cases import hard_cases

import diffterra as dt
import diffterra.presets as P


def test_pytrees_and_replace(paper):
    wheel, soil, angles = paper
    assert len(jax.tree.leaves(wheel)) == 2
    assert len(jax.tree.leaves(soil)) == 6
    assert len(jax.tree.leaves(angles)) == 4
    soil2 = dataclasses.replace(soil, n=1.0)
    assert soil2.n == 1.0 and soil2.kc == soil.kc
    with pytest.raises(dataclasses.FrozenInstanceError):
        soil.n = 2.0
    sol = dt.solve(wheel, soil, angles, 5000.0, 0.2)
    assert isinstance(jax.tree.map(lambda x: x, sol), dt.Solution)


def test_broadcasting_matches_loop(paper):
    wheel, soil, angles = paper
    loads = np.array([3000.0, 5000.0, 7000.0])[:, None]
    slips = np.array([0.1, 0.2, 0.3, 0.4])[None, :]
    batch = dt.solve(wheel, soil, angles, loads, slips)
    assert batch.sinkage.shape == (3, 4)
    one = dt.solve(wheel, soil, angles, 5000.0, 0.3)
    np.testing.assert_allclose(batch.sinkage[1, 2], one.sinkage, rtol=1e-12)
    np.testing.assert_allclose(batch.drawbar_pull[1, 2], one.drawbar_pull, rtol=1e-12)
    # parameters broadcast too: an array of n
    soils = dataclasses.replace(soil, n=jnp.array([0.8, 0.92]))
    two = dt.solve(wheel, soils, angles, 5000.0, 0.3)
    np.testing.assert_allclose(two.sinkage[1], one.sinkage, rtol=1e-12)


def test_jit_vmap(paper):
    wheel, soil, angles = paper
    f = jax.jit(lambda w, s: dt.solve(wheel, soil, angles, w, s).drawbar_pull)
    loads = jnp.array([4000.0, 6000.0])
    v = jax.vmap(f)(loads, jnp.array([0.2, 0.3]))
    ref = dt.solve(wheel, soil, angles, loads, jnp.array([0.2, 0.3])).drawbar_pull
    np.testing.assert_allclose(v, ref, rtol=1e-12)
    # vmap over a batch of soils (pytree with array leaves)
    soils = jax.tree.map(lambda x: jnp.full((3,), x), soil)
    soils = dataclasses.replace(soils, c=jnp.array([3e3, 4.1e3, 5e3]))
    out = jax.vmap(lambda so: dt.solve(wheel, so, angles, 5000.0, 0.2).drawbar_pull)(soils)
    direct = dt.solve(wheel, soils, angles, 5000.0, 0.2).drawbar_pull
    np.testing.assert_allclose(out, direct, rtol=1e-12)
    assert out[0] < out[1] < out[2]  # more cohesion, more pull


def test_large_batch_chunked_equals_small(paper):
    """Batches above the chunk size are solved chunk by chunk; results are identical."""
    wheel, soil, angles = paper
    rng = np.random.default_rng(0)
    loads = rng.uniform(1000, 9000, 2500)
    slips = rng.uniform(-0.5, 0.9, 2500)
    big = dt.solve(wheel, soil, angles, loads, slips)
    small = dt.solve(wheel, soil, angles, loads[-7:], slips[-7:])
    np.testing.assert_allclose(big.sinkage[-7:], small.sinkage, rtol=1e-12)
    assert bool(jnp.all(big.converged))
    assert np.max(np.abs(np.asarray(big.residual)) / loads) <= 1e-10


def test_float32(paper):
    """float32 runs everywhere; it reaches |Fz − W| ≤ 1.5e-5 W and ~1e-5 relative accuracy."""
    wheel, soil, angles = jax.tree.map(lambda x: np.float32(x), paper)
    load, slip = np.float32(5000.0), np.float32(0.25)
    sol32 = dt.solve(wheel, soil, angles, load, slip)
    assert sol32.sinkage.dtype == jnp.float32
    assert bool(sol32.converged)
    assert abs(float(sol32.residual)) <= 1.5e-5 * 5000.0
    sol64 = dt.solve(*paper, 5000.0, 0.25)
    for f in ("sinkage", "drawbar_pull", "torque", "theta_f"):
        assert abs(float(getattr(sol32, f)) / float(getattr(sol64, f)) - 1) < 1e-4, f
    g32 = jax.grad(lambda s: dt.solve(wheel, soil, angles, load, s).drawbar_pull)(slip)
    g64 = jax.grad(lambda s: dt.solve(*paper, 5000.0, s).drawbar_pull)(0.25)
    assert g32.dtype == jnp.float32 and abs(float(g32) / float(g64) - 1) < 1e-3


@pytest.mark.parametrize("case", hard_cases(), ids=[c[0] for c in hard_cases()])
def test_hard_cases_finite_with_finite_gradients(case):
    _, wheel, soil, angles, load, slip = case

    def outputs(params, load, slip):
        wheel, soil, angles = params
        sol = dt.solve(wheel, soil, angles, load, slip, throw=False)
        return jnp.stack([sol.sinkage, sol.drawbar_pull, sol.torque, sol.theta_f,
                          sol.theta_m, sol.theta_r])

    params = (wheel, soil, angles)
    vals = outputs(params, load, slip)
    assert bool(jnp.all(jnp.isfinite(vals)))
    grads = jax.jacfwd(outputs, argnums=(0, 1, 2))(params, load, slip)
    for leaf in jax.tree.leaves(grads):
        assert bool(jnp.all(jnp.isfinite(leaf)))
    rev = jax.jacrev(outputs, argnums=(0, 1, 2))(params, load, slip)
    for leaf in jax.tree.leaves(rev):
        assert bool(jnp.all(jnp.isfinite(leaf)))


def test_zero_load_and_zero_sinkage(paper):
    wheel, soil, angles = paper
    sol = dt.solve(wheel, soil, angles, 0.0, 0.2)
    assert float(sol.sinkage) == 0.0 and bool(sol.converged)
    g = jax.grad(lambda w: dt.solve(wheel, soil, angles, w, 0.2).sinkage)(0.0)
    assert np.isfinite(float(g))
    out = dt.forces(wheel, soil, angles, 0.0, 0.2)
    assert float(out.vertical_force) == 0.0
    gz = jax.grad(lambda z: dt.forces(wheel, soil, angles, z, 0.2).drawbar_pull)(0.0)
    assert np.isfinite(float(gz))


def test_fz_increasing_below_axle():
    """Fz(z) increases on [0, r] for the presets (justifies the capacity check at z = r)."""
    for name, soil in P.SOILS.items():
        z = np.linspace(1e-4, P.PAPER_WHEEL.radius, 200)
        for s in (-0.5, 0.0, 0.4, 1.0):
            fz = np.asarray(dt.forces(P.PAPER_WHEEL, soil, P.paper_angles("clay-w20", 5000.0),
                                      z, s).vertical_force)
            assert np.all(np.diff(fz) > 0), (name, s)


# ---------------------------------------------------------------- bad input and failures


BAD = [
    ("Wheel.radius", lambda w, s, a: (dt.Wheel(-0.4, w.width), s, a), {}),
    ("Wheel.radius", lambda w, s, a: (dt.Wheel(0.0, w.width), s, a), {}),
    ("Wheel.width", lambda w, s, a: (dt.Wheel(w.radius, 0.0), s, a), {}),
    ("Soil.K", lambda w, s, a: (w, dataclasses.replace(s, K=0.0), a), {}),
    ("Soil.n", lambda w, s, a: (w, dataclasses.replace(s, n=-0.1), a), {}),
    ("Soil.kc / Wheel.width + Soil.kphi",
     lambda w, s, a: (dt.Wheel(w.radius, 0.02), s, a), {}),  # narrow wheel, Table 3 kc < 0
    ("load", lambda w, s, a: (w, s, a), {"load": -1.0}),
    ("slip", lambda w, s, a: (w, s, a), {"slip": -1.0}),
    ("slip", lambda w, s, a: (w, s, a), {"slip": 1.2}),
    ("Soil.c", lambda w, s, a: (w, dataclasses.replace(s, c=np.nan), a), {}),
    ("load", lambda w, s, a: (w, s, a), {"load": np.inf}),
    ("ContactAngles.a0", lambda w, s, a: (w, s, dt.ContactAngles(0.9, 0.8, -0.4, 0.0)), {}),
]


@pytest.mark.parametrize("field,make,kw", BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_bad_input_raises_naming_field(field, make, kw, paper):
    wheel, soil, angles = make(*paper)
    args = {"load": 5000.0, "slip": 0.2, **kw}
    with pytest.raises(ValueError, match=field.replace(".", r"\.").replace("+", r"\+")
                       .replace("/", "/")):
        dt.solve(wheel, soil, angles, **args)
    if "load" not in kw:
        with pytest.raises(ValueError):
            dt.forces(wheel, soil, angles, sinkage=0.05, slip=args["slip"])


def test_over_capacity_raises_eagerly_and_flags_under_jit(paper):
    wheel, soil, angles = paper
    cap = float(dt.load_capacity(wheel, soil, angles, 0.3))
    assert cap > 7000.0
    load = 1.2 * cap
    with pytest.raises(dt.SinkageError) as err:
        dt.solve(wheel, soil, angles, load, 0.3)
    msg = str(err.value)
    assert f"{load:.6g}" in msg and "slip=0.3" in msg and f"{cap:.6g}" in msg
    sol = jax.jit(lambda w: dt.solve(wheel, soil, angles, w, 0.3))(load)
    assert not bool(sol.converged) and int(sol.status) == dt.Status.OVER_CAPACITY
    assert all(bool(jnp.isfinite(x)) for x in (sol.sinkage, sol.drawbar_pull, sol.torque))
    assert float(sol.sinkage) == pytest.approx(float(wheel.radius))
    # just below capacity still converges
    ok = dt.solve(wheel, soil, angles, 0.99 * cap, 0.3)
    assert bool(ok.converged) and float(ok.sinkage) < float(wheel.radius)
    # in a batch, throw=False returns flags per entry
    mixed = dt.solve(wheel, soil, angles, jnp.array([5000.0, load]), 0.3, throw=False)
    assert mixed.converged.tolist() == [True, False]


def test_a_tolerance_below_rounding_stops_at_the_root_and_says_so(paper):
    """rtol = 1e-15 W is finer than the quadrature's rounding for most of a batch of 200
    operating points (2–9 kN, slip 0–0.6): the entries that cannot meet it stop where their
    steps fall below z's rounding (status 3, stalled), at the default solve's sinkage to
    1e-9, instead of bisecting a bracket whose far end is still the start (which left
    sinkages 70 % off after 8 steps, measured before the stop); eagerly it raises, naming
    the residual and the way out."""
    wheel, soil, angles = paper
    rng = np.random.default_rng(1)
    loads, slips = rng.uniform(2000.0, 9000.0, 200), rng.uniform(0.0, 0.6, 200)
    ref = dt.solve(wheel, soil, angles, loads, slips)
    assert bool(jnp.all(ref.converged))
    tight = dt.solve(wheel, soil, angles, loads, slips, rtol=1e-15, max_steps=8, throw=False)
    status = np.asarray(tight.status)
    assert set(status.tolist()) <= {dt.Status.CONVERGED, dt.Status.STALLED}
    assert (status == dt.Status.STALLED).sum() > 10
    np.testing.assert_allclose(tight.sinkage, ref.sinkage, rtol=1e-9)
    assert np.all(np.abs(np.asarray(tight.residual)[status == 3]) > 1e-15 * loads[status == 3])
    with pytest.raises(dt.SinkageError, match="rounding.*larger rtol"):
        dt.solve(wheel, soil, angles, loads, slips, rtol=1e-15, max_steps=8)


def test_every_error_is_a_diffterra_error_and_the_builtin_a_reader_expects():
    """One base class: `except dt.DiffterraError` catches each of diffterra's errors, and each
    still is the built-in error its handlers were written for; real failures of the model
    and of the image path are caught by the base class."""
    import diffterra.sph
    import diffterra.vision
    import inverse
    from diffterra.invert import InputError

    kinds = {dt.SinkageError: ValueError, dt.SlipError: ValueError,
             diffterra.sph.SPHError: RuntimeError,
             diffterra.vision.ImageError: ValueError, inverse.DataError: ValueError,
             InputError: Exception}
    for cls, builtin in kinds.items():
        assert issubclass(cls, dt.DiffterraError) and issubclass(cls, builtin), cls
    wheel, soil, angles = P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0)
    with pytest.raises(dt.DiffterraError):
        dt.solve(wheel, soil, angles, 1e7, 0.2)          # over capacity: SinkageError
    with pytest.raises(dt.DiffterraError):
        diffterra.vision.contact_angles_from_image(np.zeros((4, 4)))   # not an RGB image


def test_quadrature_setting_validation():
    with pytest.raises(ValueError, match="order"):
        dt.Quadrature(order=1)
    with pytest.raises(ValueError, match="power"):
        dt.Quadrature(order=4, power=0)


def test_public_namespaces_list_what_users_call():
    """Every name in a public namespace's __all__ resolves; the SPH internals stay out of it
    (importable from their modules)."""
    import diffterra.sph
    import diffterra.vision
    import inverse

    for module in (dt, inverse, diffterra.sph, diffterra.vision):
        assert len(set(module.__all__)) == len(module.__all__)
        for name in module.__all__:
            assert hasattr(module, name), (module.__name__, name)
    for internal in ("build_neighbours", "return_map", "capacities", "FLAGS"):
        assert internal not in diffterra.sph.__all__
    assert {"solve", "forces", "Soil", "FAST_QUADRATURE"} <= set(dt.__all__)
    assert {"wheel_run", "WheelRun", "RigidWheel"} <= set(diffterra.sph.__all__)
