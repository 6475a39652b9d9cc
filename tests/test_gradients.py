"""Exact gradients: implicit differentiation against finite differences of the reference."""

import warnings

import jax
import jax.numpy as jnp
import jax.test_util
import numpy as np
import pytest
from cases import hard_cases

import diffterra as dt
from diffterra._sinkage import _solve
from diffterra._validation import scipy_reference as ref

NAMES = ["radius", "width", "kc", "kphi", "n", "c", "phi", "K", "a0", "a1", "b0", "b1",
         "load", "slip"]
OUTPUTS = ["sinkage", "drawbar_pull", "torque", "theta_f", "theta_m", "theta_r"]


def pack(wheel, soil, angles, load, slip):
    return np.array(ref.params(wheel, soil, angles) + (load, slip))


def unpack(x):
    return (dt.Wheel(x[0], x[1]), dt.Soil(*x[2:8]), dt.ContactAngles(*x[8:12]), x[12], x[13])


def model_outputs(x, implicit=True):
    if implicit:
        sol = dt.solve(*unpack(x), throw=False)
    else:
        sol = _solve(*unpack(x), dt.Quadrature(), None, 60, implicit=False)
    return jnp.stack([getattr(sol, f) for f in OUTPUTS])


def reference_outputs(x):
    p = tuple(x[:12])
    load, slip = x[12], x[13]
    z, fx, fz, t = ref.solve(load, slip, *p)
    tf, tm, tr = ref.angles(z, p[0], *p[8:12], slip)
    return np.array([z, fx, t, tf, tm, tr])


def scales(x):
    # typical magnitude of each parameter, so that steps and comparisons are relative
    s = np.abs(x).copy()
    s[np.array(NAMES) == "b1"] = 1.0
    s[np.array(NAMES) == "a1"] = np.maximum(s[np.array(NAMES) == "a1"], 1.0)
    s[np.array(NAMES) == "slip"] = np.maximum(s[np.array(NAMES) == "slip"], 0.1)
    return np.maximum(s, 1e-300)


def valid(x):
    a0, a1, b0, b1, slip = x[8], x[9], x[10], x[11], x[13]
    return b0 + b1 * slip <= a0 + a1 * slip <= 1.0


def fd_jacobian(x, rel_step=1e-6):
    """Central differences; at the edge of the valid domain (θr = θm) a one-sided second-order
    difference towards the valid side, the derivative the model's formulas continue."""
    s = scales(x)
    cols = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(x.size):
            h = rel_step * s[i]
            step = np.zeros_like(x)
            step[i] = h
            if valid(x + step) and valid(x - step):
                col = (reference_outputs(x + step) - reference_outputs(x - step)) / (2 * h)
            else:
                sign = 1.0 if valid(x + step) else -1.0
                f0, f1, f2 = (reference_outputs(x + k * sign * step) for k in (0, 1, 2))
                col = sign * (-3 * f0 + 4 * f1 - f2) / (2 * h)
            cols.append(col)
    return np.stack(cols, axis=1)


def assert_jacobians_close(jac, ref_jac, x, rtol):
    # compare elasticities x_i ∂y/∂x_i, relative to the largest one of each output
    s = scales(x)
    a, b = jac * s, ref_jac * s
    for k, out in enumerate(OUTPUTS):
        scale = np.max(np.abs(b[k]))
        err = np.abs(a[k] - b[k]) / scale
        worst = int(np.argmax(err))
        assert err[worst] <= rtol, f"d{out}/d{NAMES[worst]}: {a[k, worst]} vs {b[k, worst]}"


GRAD_CASES = {c[0]: c for c in hard_cases()}


@pytest.mark.parametrize("case", ["paper", "n0.5", "skid-0.5"])
def test_jacobian_matches_finite_differences(case, paper):
    if case == "paper":
        x = pack(*paper, 5000.0, 0.25)
    else:
        x = pack(*GRAD_CASES[case][1:])
    jac = np.asarray(jax.jacfwd(model_outputs)(jnp.asarray(x)))
    assert_jacobians_close(jac, fd_jacobian(x), x, rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(set(GRAD_CASES) - {"thm=thf"}))
def test_jacobian_matches_finite_differences_hard(case):
    x = pack(*GRAD_CASES[case][1:])
    jac = np.asarray(jax.jacfwd(model_outputs)(jnp.asarray(x)))
    ref_jac = fd_jacobian(x)
    if case == "thm=thr":
        # θr = θm is the edge of the valid domain θr ≤ θm: the derivatives that move θm or θr
        # off it (a0, a1, b0, b1) exist only one-sidedly, and the model does not return the
        # valid side's limit (known limitation, see the issue notes). Just inside the domain
        # all agree: test_jacobian_near_thm_equals_thr.
        keep = ~np.isin(NAMES, ["a0", "a1", "b0", "b1"])
        jac, ref_jac, x = jac[:, keep], ref_jac[:, keep], x
        s = scales(x)[keep]
        for k in range(len(OUTPUTS)):
            a, b = jac[k] * s, ref_jac[k] * s
            assert np.max(np.abs(a - b)) <= 1e-5 * np.max(np.abs(b))
        return
    assert_jacobians_close(jac, ref_jac, x, rtol=1e-5)


@pytest.mark.slow
def test_jacobian_near_thm_equals_thr():
    _, wheel, soil, _, load, slip = GRAD_CASES["thm=thr"]
    x = pack(wheel, soil, dt.ContactAngles(0.0, 0.0, -1e-3, 0.0), load, slip)
    jac = np.asarray(jax.jacfwd(model_outputs)(jnp.asarray(x)))
    assert_jacobians_close(jac, fd_jacobian(x, rel_step=1e-7), x, rtol=1e-5)


def test_reverse_mode_equals_forward_mode(paper):
    x = jnp.asarray(pack(*paper, 5000.0, 0.25))
    fwd = jax.jacfwd(model_outputs)(x)
    rev = jax.jacrev(model_outputs)(x)
    np.testing.assert_allclose(rev, fwd, rtol=1e-10, atol=1e-14 * float(jnp.max(jnp.abs(fwd))))


def test_implicit_equals_unrolled(paper):
    """Implicit differentiation agrees with differentiating through the solver iterations."""
    x = jnp.asarray(pack(*paper, 6000.0, 0.3))
    implicit = np.asarray(jax.jacfwd(model_outputs)(x))
    unrolled = np.asarray(jax.jacfwd(lambda y: model_outputs(y, implicit=False))(x))
    s = scales(np.asarray(x))
    a, b = implicit * s, unrolled * s
    for k in range(len(OUTPUTS)):
        assert np.max(np.abs(a[k] - b[k])) <= 1e-6 * np.max(np.abs(b[k]))


def test_forces_gradients_check_grads(paper):
    """jax.test_util.check_grads on the fixed-sinkage forces (fwd and rev, numerical JVPs)."""
    wheel, soil, angles = paper

    def f(z, s, n, kc):
        out = dt.forces(wheel, dt.Soil(kc, soil.kphi, n, soil.c, soil.phi, soil.K), angles,
                        z, s)
        return jnp.stack([out.drawbar_pull, out.vertical_force, out.torque])

    jax.test_util.check_grads(f, (0.05, 0.2, 0.92, -51e3), order=1, modes=("fwd", "rev"),
                              eps=1e-6, rtol=1e-5)


@pytest.mark.parametrize("quadrature", [dt.DEFAULT_QUADRATURE, dt.FAST_QUADRATURE],
                         ids=["default", "fast"])
def test_batched_solve_takes_the_fused_path_and_agrees_with_single_solves(quadrature):
    """A large batch solves with Fx and T from every iteration's pass (node values kept once,
    `_wheel_soil._materialise`; at the fast rule's order the nodes also lie on one flat axis);
    single solves take the other path (Fz alone, then a forces pass, nodes as (piece, node)).
    Values, forward- and reverse-mode derivatives must agree between the two, and the
    batch's reverse-mode gradient with central differences."""
    import diffterra.presets as P
    from diffterra._wheel_soil import _MATERIALISE_FROM, _flat_layout

    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 7000.0)
    rng = np.random.default_rng(3)
    size = -(-_MATERIALISE_FROM // (4 * quadrature.order))   # the smallest fused batch
    loads = rng.uniform(2000.0, 9000.0, size)
    slips = rng.uniform(-0.3, 0.6, size)
    assert 4 * quadrature.order < _MATERIALISE_FROM                 # single: not fused
    assert _flat_layout(quadrature.order) == (quadrature is dt.FAST_QUADRATURE)

    def pull_and_torque(c, load, slip):
        soil = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, P.CLAY_W20.n, c, P.CLAY_W20.phi,
                       P.CLAY_W20.K)
        sol = dt.solve(wheel, soil, angles, load, slip, quadrature=quadrature)
        return jnp.stack([sol.sinkage, sol.drawbar_pull, sol.torque])

    c = jnp.asarray(P.CLAY_W20.c)
    batch = np.asarray(pull_and_torque(c, loads, slips))
    single = np.stack([np.asarray(pull_and_torque(c, w, s)) for w, s in zip(loads, slips)], -1)
    np.testing.assert_allclose(batch, single, rtol=1e-12, atol=1e-12)
    d_batch = np.asarray(jax.jacfwd(pull_and_torque)(c, loads, slips))
    d_single = np.stack([np.asarray(jax.jacfwd(pull_and_torque)(c, w, s))
                         for w, s in zip(loads[:6], slips[:6])], -1)
    np.testing.assert_allclose(d_batch[:, :6], d_single, rtol=1e-9, atol=1e-15)
    # reverse mode through the fused path (the kept node values' tangents transposed)
    total = lambda c: jnp.sum(pull_and_torque(c, loads, slips)[1])  # noqa: E731
    g = float(jax.grad(total)(c))
    assert g == pytest.approx(float(np.sum(d_batch[1])), rel=1e-10)
    h = 1.0   # Pa, against c ≈ 4.8 kPa
    fd = (float(total(c + h)) - float(total(c - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-6)


def test_a_few_entries_left_evaluate_alone_and_agree_with_whole_batch_steps(monkeypatch):
    """With `_sinkage.STRAGGLERS` set, a step that leaves at most that many entries of a
    batch to evaluate evaluates only those, gathered (`_bracketed_secant`'s `evaluate_at`).
    On the benchmark's sample (loads 2–9 kN, slips 0–0.6, the paper's 20 % clay) entries at
    high load and slip need one step more than the rest (0.2 % of a large sample; eight
    placed there), so the path is taken; the batch must converge everywhere and equal, to
    rounding, the same batch solved with every step evaluating every entry, in the sinkage,
    the forces and their derivative in c."""
    import diffterra.presets as P
    from diffterra import _sinkage

    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 5000.0)
    rng = np.random.default_rng(0)
    # the sample, and eight entries in its corner, where one more step is needed
    loads = jnp.asarray(np.r_[rng.uniform(2000.0, 9000.0, 992), np.linspace(8800, 8990, 8)])
    slips = jnp.asarray(np.r_[rng.uniform(0.0, 0.6, 992), np.linspace(0.58, 0.6, 8)])

    def outputs(c):
        soil = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, P.CLAY_W20.n, c, P.CLAY_W20.phi,
                       P.CLAY_W20.K)
        sol = _solve(wheel, soil, angles, loads, slips, dt.FAST_QUADRATURE, None, 50)
        return jnp.stack([sol.sinkage, sol.drawbar_pull, sol.torque]), sol

    c = jnp.asarray(P.CLAY_W20.c)
    monkeypatch.setattr(_sinkage, "STRAGGLERS", 32)   # on (the default is off)
    solve = jax.jit(outputs)
    (gathered, sol) = solve(c)
    d_gathered = jax.jit(jax.jacfwd(lambda c: outputs(c)[0]))(c)
    it = np.asarray(sol.iterations)
    assert bool(np.all(np.asarray(sol.converged)))
    assert 0 < int(np.sum(it == it.max())) <= _sinkage.STRAGGLERS < 0.1 * it.size
    monkeypatch.setattr(_sinkage, "STRAGGLERS", 0)   # every step evaluates every entry
    (whole, sol_whole) = jax.jit(lambda c: outputs(c))(c)   # a fresh trace
    d_whole = jax.jit(jax.jacfwd(lambda c: outputs(c)[0]))(c)
    np.testing.assert_array_equal(np.asarray(sol_whole.iterations), it)
    np.testing.assert_allclose(np.asarray(gathered), np.asarray(whole), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(np.asarray(d_gathered), np.asarray(d_whole), rtol=1e-11,
                               atol=1e-12)


def test_batch_jacobian_over_tangent_groups_matches_single_wheels():
    """Past `_TANGENT_NODES` node values the implicit derivative's tangent pass runs over
    groups of wheels (the last group padded): the batch's Jacobian in nine parameters must
    match single-wheel Jacobians, at the first, a middle and the padded last entries."""
    import diffterra.presets as P
    from diffterra._sinkage import _TANGENT_NODES

    wheel, angles0 = P.PAPER_WHEEL, P.paper_angles("clay-w20", 7000.0)
    quadrature = dt.FAST_QUADRATURE
    group = _TANGENT_NODES // (4 * quadrature.order)
    size = 2 * group + 2                      # three equal groups, the last one padded
    groups = -(-size // group)
    assert groups == 3 and groups * -(-size // groups) > size
    assert size * 4 * quadrature.order > 2 * _TANGENT_NODES            # grouped at all
    rng = np.random.default_rng(5)
    loads = rng.uniform(2000.0, 9000.0, size)
    slips = rng.uniform(-0.3, 0.6, size)
    x0 = jnp.array([P.CLAY_W20.kc, P.CLAY_W20.kphi, P.CLAY_W20.n, P.CLAY_W20.c,
                    P.CLAY_W20.phi, P.CLAY_W20.K, angles0.a0, angles0.a1, angles0.b0])

    def outputs(x, load, slip):
        soil = dt.Soil(*(x[i] for i in range(6)))
        angles = dt.ContactAngles(x[6], x[7], x[8], angles0.b1)
        sol = dt.solve(wheel, soil, angles, load, slip, quadrature=quadrature)
        return jnp.stack([sol.sinkage, sol.drawbar_pull, sol.torque])

    jac = np.asarray(jax.jacfwd(outputs)(x0, loads, slips))   # (3, size, 9)
    for i in (0, group // 2, size // 2, size - 1):
        single = np.asarray(jax.jacfwd(outputs)(x0, loads[i], slips[i]))
        np.testing.assert_allclose(jac[:, i], single, rtol=1e-9, atol=1e-12 * np.abs(single).max())


def test_batch_past_one_chunk_matches_single_wheels():
    """Batches of more than `_sinkage.CHUNK` wheels are solved chunk by chunk (`lax.map`, the
    last chunk padded): values and the derivative w.r.t. c at the first, the chunk-edge and
    the last entries must match single-wheel solves."""
    import diffterra.presets as P
    from diffterra._sinkage import CHUNK

    wheel, angles = P.PAPER_WHEEL, P.paper_angles("clay-w20", 7000.0)
    size = CHUNK + 6
    rng = np.random.default_rng(11)
    loads = rng.uniform(2000.0, 9000.0, size)
    slips = rng.uniform(-0.3, 0.6, size)

    def outputs(c, load, slip):
        soil = dt.Soil(P.CLAY_W20.kc, P.CLAY_W20.kphi, P.CLAY_W20.n, c, P.CLAY_W20.phi,
                       P.CLAY_W20.K)
        sol = dt.solve(wheel, soil, angles, load, slip, quadrature=dt.FAST_QUADRATURE)
        return jnp.stack([sol.sinkage, sol.drawbar_pull, sol.torque])

    c = jnp.asarray(P.CLAY_W20.c)
    values, d_c = (np.asarray(a) for a in jax.jvp(lambda c: outputs(c, loads, slips), (c,),
                                                  (jnp.ones_like(c),)))
    for i in (0, CHUNK - 1, CHUNK, size - 1):
        v, d = jax.jvp(lambda c, i=i: outputs(c, loads[i], slips[i]), (c,), (jnp.ones_like(c),))
        np.testing.assert_allclose(values[:, i], np.asarray(v), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d_c[:, i], np.asarray(d), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("size", [1, 400], ids=["single", "materialised"])
def test_arc_sensitivities_match_forward_mode_of_the_integrals(size):
    """The implicit derivative reads the arc integrals' partials w.r.t. their nine per-wheel
    inputs from `_arc_sensitivities`: six stress-law partials by hand (`_rim_stress_partials`)
    and three geometry ones by forward mode. Each must equal forward mode through the plain
    integrals (`_integrals`), drive and skid, with and without the kept node values."""
    import diffterra.presets as P
    from diffterra._wheel_soil import (
        _MATERIALISE_FROM,
        _arc_inputs,
        _arc_sensitivities,
        _ArcInputs,
        _integrals,
        _params,
    )

    quadrature = dt.FAST_QUADRATURE
    assert (size * 4 * quadrature.order >= _MATERIALISE_FROM) == (size > 1)
    rng = np.random.default_rng(7)
    z = rng.uniform(0.01, 0.12, size)
    slip = rng.uniform(-0.4, 0.6, size)
    wheel, soil, angles, (zz, ss) = _params(P.PAPER_WHEEL, P.CLAY_W20,
                                            P.paper_angles("clay-w20", 5000.0), z, slip)
    inp = _arc_inputs(wheel, soil, angles, zz, ss)
    integrals, sens = jax.jit(lambda i: _arc_sensitivities(i, quadrature))(inp)
    plain = jax.jit(lambda i: _integrals(i, quadrature))
    np.testing.assert_allclose(np.stack(integrals), plain(inp), rtol=1e-13, atol=0)
    for field in _ArcInputs._fields:
        value = getattr(inp, field)
        tangent = inp._replace(**{f: jnp.zeros_like(value) for f in _ArcInputs._fields})
        tangent = tangent._replace(**{field: jnp.ones_like(value)})
        _, expected = jax.jvp(plain, (inp,), (tangent,))
        got = np.stack(getattr(sens, field))
        scale = np.abs(np.asarray(expected)).max(axis=-1, keepdims=True)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12 * scale.max(),
                                   err_msg=field)
