"""Joint inversion (`inverse.fit`) and the paper's linear fit against synthetic data whose truth
is known: exact recovery without noise, interval coverage with noise, identifiability."""

import dataclasses
import math

import numpy as np
import pytest

import diffterra as dt
import diffterra.presets as P
import inverse as inv
from inverse._params import PARAMETERS, Transform, as_pytrees
from inverse.synthetic import default_start, default_truth, synthetic_dataset

SIX = ("a0", "a1", "b0", "kc", "kphi", "n")
TRUTH = default_truth()
START = default_start()  # each free parameter 30 % off the truth


def _start():
    return as_pytrees(START)


def _rel_err(result, names, truth=TRUTH):
    return {p: abs(result.params[p] / truth[p] - 1) for p in names}


@pytest.fixture(scope="module")
def clean():
    return synthetic_dataset()  # paper's 4 slips × 2 loads, plates at 35 and 50 mm


def test_start_is_30_percent_off():
    assert all(abs(START[p] / TRUTH[p] - 1) >= 0.3 - 1e-12 for p in SIX)


def test_noise_free_recovers_all_six(clean):
    obs, plates = clean
    res = inv.fit(obs, plates, soil=_start()[0], angles=_start()[1])
    assert res.converged and res.rank == 6 and not res.warnings
    assert max(_rel_err(res, SIX).values()) <= 1e-6, _rel_err(res, SIX)
    assert res.cost < 1e-12
    # the fitted model reproduces the observations it was fitted to
    np.testing.assert_allclose(res.predictions["drawbar_pull"], obs.drawbar_pull, rtol=1e-8)


def test_missing_values_still_recover(clean):
    obs, plates = clean
    rng = np.random.default_rng(3)
    drop = {q: rng.random(len(obs)) < 0.3 for q in inv.QUANTITIES}
    holey = dataclasses.replace(obs, **{q: np.where(drop[q], np.nan, getattr(obs, q))
                                        for q in inv.QUANTITIES})
    res = inv.fit(holey, plates, soil=_start()[0], angles=_start()[1])
    assert res.dof == holey.count() + len(plates) - 6 < obs.count() + len(plates) - 6
    assert max(_rel_err(res, SIX).values()) <= 1e-6
    for q in inv.QUANTITIES:  # unobserved entries have no residual
        assert np.all(np.isnan(res.residuals[q][drop[q]]))


@pytest.mark.slow  # identifiability path; recovery and coverage stay fast
def test_single_width_no_plates_warns_and_fits_the_combination(clean):
    obs, _ = clean
    res = inv.fit(obs, None, soil=_start()[0], angles=_start()[1])
    assert math.isnan(res.params["kc"]) and math.isnan(res.params["kphi"])
    assert math.isnan(res.stderr["kc"]) and math.isnan(res.stderr["kphi"])
    text = " ".join(res.warnings)
    assert "kc and kphi cannot be separated" in text
    assert "second wheel width" in text and "two plate widths" in text
    b = P.PAPER_WHEEL.width
    (name, comb), = res.combinations.items()
    assert comb["width_m"] == b
    assert comb["value"] == pytest.approx(TRUTH["kc"] / b + TRUTH["kphi"], rel=1e-6)
    assert max(_rel_err(res, ("a0", "a1", "b0", "n")).values()) <= 1e-6
    assert res.rank == 5


@pytest.mark.slow
def test_second_wheel_width_separates_kc_kphi():
    a, _ = synthetic_dataset(plate_widths=())
    b, _ = synthetic_dataset(wheel=dt.Wheel(0.30, 0.15), plate_widths=())
    both = inv.Observations.create(
        np.r_[a.load, b.load], np.r_[a.slip, b.slip], wheel_radius=np.r_[a.wheel_radius,
                                                                      b.wheel_radius],
        wheel_width=np.r_[a.wheel_width, b.wheel_width],
        **{q: np.r_[getattr(a, q), getattr(b, q)] for q in inv.QUANTITIES})
    res = inv.fit(both, None, soil=_start()[0], angles=_start()[1])
    assert res.rank == 6 and not res.combinations
    assert max(_rel_err(res, SIX).values()) <= 1e-6


def _coverage(seeds):
    hits, z = [], []
    for seed in seeds:
        obs, plates = synthetic_dataset(noise=0.01, angle_noise=math.radians(0.5), seed=seed)
        res = inv.fit(obs, plates, soil=_start()[0], angles=_start()[1])
        assert res.converged
        for p in SIX:
            lo, hi = res.interval(p, 0.95)
            hits.append(lo <= TRUTH[p] <= hi)
            z.append((res.params[p] - TRUTH[p]) / res.stderr[p])
    return np.asarray(hits).reshape(len(seeds), 6), np.asarray(z).reshape(len(seeds), 6)


def test_interval_coverage_near_nominal():
    """1 % noise (0.5° on angles, matching the default scales) over 80 seeds: 95 % intervals
    contain the truth at about the nominal rate, and the standardised errors have unit
    spread. Bounds: the binomial 3σ band for 80 draws (rate; its upper end, 1.02, cannot
    fail, so too wide intervals are caught by the spread of z instead) and for the pooled
    480."""
    hits, z = _coverage(range(80))
    assert 0.87 <= hits.mean(axis=0).min()
    assert 0.92 <= hits.mean() <= 0.98
    assert np.all((0.75 < z.std(axis=0)) & (z.std(axis=0) < 1.25))


@pytest.mark.slow
def test_interval_coverage_many_seeds():
    hits, z = _coverage(range(1000, 1400))
    assert 0.92 <= hits.mean(axis=0).min() and hits.mean(axis=0).max() <= 0.98
    assert np.all(np.abs(z.mean(axis=0)) < 0.2)


def test_robust_loss_resists_a_misdetected_angle(clean):
    obs, plates = clean
    theta_m = obs.theta_m.copy()
    theta_m[2] += math.radians(8.0)  # one image angle misread by 8°
    bad = dataclasses.replace(obs, theta_m=theta_m)
    kw = dict(soil=_start()[0], angles=_start()[1])
    plain = inv.fit(bad, plates, **kw)
    robust = inv.fit(bad, plates, loss="soft_l1", f_scale=3.0, **kw)
    err_plain = max(_rel_err(plain, ("a0", "a1")).values())
    err_robust = max(_rel_err(robust, ("a0", "a1")).values())
    assert err_plain > 0.02  # least squares is pulled off by the outlier
    assert err_robust < err_plain / 5
    assert any(f"line {obs.line[2]}: the theta_m residual" in w for w in robust.warnings)


@pytest.mark.slow  # an alternative optimiser; LM (the default) stays in the fast suite
def test_lbfgs_agrees_with_lm():
    obs, plates = synthetic_dataset(noise=0.01, angle_noise=math.radians(0.5), seed=7)
    kw = dict(soil=_start()[0], angles=_start()[1])
    lm = inv.fit(obs, plates, **kw)
    lb = inv.fit(obs, plates, solver="lbfgs", **kw)
    assert lb.converged
    for p in SIX:
        assert lb.params[p] == pytest.approx(lm.params[p], rel=1e-6)
    assert lb.cost == pytest.approx(lm.cost, rel=1e-9)


def test_host_lm_takes_jaxopts_steps():
    """The "lm" loop (stepped on the host around one compiled model + Jacobian) with jaxopt's
    damping μ·I follows jaxopt's compiled Levenberg–Marquardt: same minimum, and with
    jaxopt's stopping tests alone (MINPACK's ftol test off: jaxopt has none) iteration counts
    within a few (the stopping test is checked at a slightly different point of the
    iteration); the ftol test only ever stops it sooner (on a fresh install it saved 4 of 50
    iterations in the flat tail, where rounding decides the step it fires at). The default
    (Marquardt's scaled damping, bounded steps) reaches the same minimum in fewer steps."""
    obs, plates = synthetic_dataset(noise=0.01, angle_noise=math.radians(0.5), seed=7)
    kw = dict(soil=_start()[0], angles=_start()[1])
    host = inv.fit(obs, plates, settings=inv.SolverSettings(scaled=False, max_step=math.inf,
                                                            ftol=0.0), **kw)
    with_ftol = inv.fit(obs, plates, settings=inv.SolverSettings(scaled=False,
                                                                 max_step=math.inf), **kw)
    assert with_ftol.converged and with_ftol.iterations <= host.iterations
    assert with_ftol.cost == pytest.approx(host.cost, rel=1e-10)
    ref = inv.fit(obs, plates, solver="jaxopt-lm", **kw)
    scaled = inv.fit(obs, plates, **kw)
    assert scaled.converged
    for p in SIX:
        assert scaled.params[p] == pytest.approx(ref.params[p], rel=1e-7), p
    assert scaled.cost == pytest.approx(ref.cost, rel=1e-10)
    assert scaled.iterations < ref.iterations, (scaled.iterations, ref.iterations)
    assert host.converged and ref.converged
    for p in SIX:
        assert host.params[p] == pytest.approx(ref.params[p], rel=1e-8), p
        assert host.stderr[p] == pytest.approx(ref.stderr[p], rel=1e-6), p
    assert host.cost == pytest.approx(ref.cost, rel=1e-10)
    assert abs(host.iterations - ref.iterations) <= 3, (host.iterations, ref.iterations)


@pytest.mark.slow
def test_adam_reaches_the_lm_minimum():
    obs, plates = synthetic_dataset(noise=0.01, angle_noise=math.radians(0.5), seed=7)
    kw = dict(soil=_start()[0], angles=_start()[1])
    lm = inv.fit(obs, plates, **kw)
    adam = inv.fit(obs, plates, solver="adam", **kw)
    assert adam.cost == pytest.approx(lm.cost, rel=1e-6)


def test_fit_rejects_bad_requests(clean):
    obs, plates = clean
    kw = dict(soil=_start()[0], angles=_start()[1])
    with pytest.raises(ValueError, match="unknown parameter 'kq'"):
        inv.fit(obs, plates, free="a0,kq", **kw)
    with pytest.raises(ValueError, match="cannot determine 6 free parameters"):
        inv.fit(inv.Observations.create(5000.0, 0.2, wheel=P.PAPER_WHEEL, drawbar_pull=800.0),
                None, **kw)
    with pytest.raises(ValueError, match="unknown loss"):
        inv.fit(obs, plates, loss="l3", **kw)
    with pytest.raises(ValueError, match="unknown solver"):
        inv.fit(obs, plates, solver="newton", **kw)


# ---------------------------------------------------------------------------------------------
# the reparametrisation


def test_transform_round_trip_and_bounds():
    rng = np.random.default_rng(0)
    widths = np.array([0.035, 0.05, 0.285])
    inside = {**TRUTH, "b1": -0.1}  # strictly inside every bound (b1 = 0 sits on one)
    slips = np.array([0.1, 0.2, 0.4])
    for free in (PARAMETERS, SIX, ("a0", "kc"), ("a1", "kphi", "b1"), ("kc", "kphi")):
        for widths_used, slips_used in ((widths, slips), (widths[2:], ())):
            tr = Transform.create(free, inside, widths_used, slips_used)
            u = tr.to_unconstrained(inside)
            back = tr.to_physical(u)
            for p in PARAMETERS:
                assert float(back[p]) == pytest.approx(inside[p], rel=1e-9), (free, p)
            for _ in range(50):  # any u maps into the admissible set
                v = {k: float(x) for k, x in tr.to_physical(rng.normal(0, 3, u.shape)).items()}
                assert 0 <= v["a0"] and 0 <= v["a1"] and v["a0"] + v["a1"] <= 1
                assert -1 <= v["b1"] <= 0 and -1 <= v["b0"] <= 1
                if "b0" in free and len(slips_used):  # θr behind θm at every slip (eqs. 6–7)
                    assert np.all(v["b0"] + v["b1"] * slips_used
                                  <= v["a0"] + v["a1"] * slips_used + 1e-12)
                assert v["n"] > 0 and v["c"] > 0 and v["K"] > 0 and 0 < v["phi"] < math.pi / 2
                assert np.all(v["kc"] / widths_used + v["kphi"] > 0)


def test_fit_keeps_the_exit_angle_behind_the_maximum_stress_angle():
    """Exit angles observed ahead of θm (θr/θf = 0.35 against θm/θf ≈ 0.1 + 0.2 s): the
    unconstrained best b0 (0.35) would put θr ahead of θm, where `diffterra.solve` refuses
    the rows. The fit ends on b0 = a0 + a1·s at the smallest slip, says so, and every row of
    its result solves."""
    soil = P.CLAY_W20
    angles = dt.ContactAngles(a0=0.1, a1=0.2, b0=-0.05, b1=0.0)
    obs, _ = synthetic_dataset(soil, angles, loads=(5000.0,), plate_widths=())
    obs = dataclasses.replace(obs, theta_r=0.35 * obs.theta_f)
    res = inv.fit(obs, None, free="a0,a1,b0", soil=soil, angles=angles)
    a0, a1, b0 = (res.params[p] for p in ("a0", "a1", "b0"))
    s_min = float(obs.slip.min())
    assert b0 == pytest.approx(a0 + a1 * s_min, abs=1e-3)  # on the bound, not at 0.35
    assert np.all(b0 <= a0 + a1 * obs.slip + 1e-9)
    text = " ".join(res.warnings)
    assert "b0 sits on the edge" in text and f"smallest slip s = {s_min:g}" in text
    assert "ahead of the maximum-stress angle" not in text  # the domain warning: not needed
    sol = dt.solve(P.PAPER_WHEEL, res.soil, res.angles, obs.load, obs.slip)  # raises outside
    assert np.all(np.asarray(sol.status) == 0)


def test_fit_warns_when_fixed_b0_leaves_theta_r_ahead_of_theta_m():
    """With b0 fixed at 0.1 and a0, a1 free, θm observed at (0.05 + 0.2 s)·θf pulls a0 + a1·s
    below b0 at the low slips (0.07, 0.09 against 0.1): the fit cannot keep θr behind θm
    there and must say where."""
    soil = P.CLAY_W20
    truth = dt.ContactAngles(a0=0.05, a1=0.2, b0=-0.05, b1=0.0)
    obs, _ = synthetic_dataset(soil, truth, loads=(5000.0,), plate_widths=(),
                               quantities=("theta_m",))
    start = dataclasses.replace(truth, a0=0.3, b0=0.1)
    res = inv.fit(obs, None, free="a0,a1", soil=soil, angles=start)
    ahead = 0.1 > res.params["a0"] + res.params["a1"] * obs.slip
    assert ahead.any() and not ahead.all()
    text = " ".join(res.warnings)
    assert f"at {int(ahead.sum())} of {len(obs)} rows" in text
    assert "ahead of the maximum-stress angle" in text


# ---------------------------------------------------------------------------------------------
# the paper's linear fit


def test_linear_fit_reproduces_known_coefficients(clean):
    obs, plates = clean
    lin = inv.linear_fit(obs, plates)
    for p in ("a0", "a1", "b0"):
        assert lin.params[p] == pytest.approx(TRUTH[p], rel=1e-12)
    assert lin.params["b1"] == 0.0 and lin.r2["theta_m_ratio"] == pytest.approx(1.0, abs=1e-12)
    for p in ("kc", "kphi", "n"):  # Bekker's plate regression, exact for eq. 1 data
        assert lin.params[p] == pytest.approx(TRUTH[p], rel=1e-9)


def test_linear_fit_per_group_matches_the_generating_sets():
    obs = []
    for load in P.PAPER_LOADS:
        angles = P.paper_angles("clay-w20", load)
        o, _ = synthetic_dataset(P.CLAY_W20, angles, loads=(load,), plate_widths=())
        obs.append(dataclasses.replace(o, group=np.full(len(o), f"{load:g} N", object)))
    both = inv.Observations(**{f.name: np.concatenate([getattr(o, f.name) for o in obs])
                               for f in dataclasses.fields(obs[0]) if f.name != "source"})
    lin = inv.linear_fit(both, by_group=True)
    for load in P.PAPER_LOADS:
        want = P.paper_angles("clay-w20", load)
        got = lin.groups[f"{load:g} N"]
        assert got["a0"] == pytest.approx(want.a0, rel=1e-12)
        assert got["a1"] == pytest.approx(want.a1, rel=1e-12)
        assert got["b0"] == pytest.approx(want.b0, rel=1e-12)
    assert "no plate curves" in " ".join(lin.warnings) and math.isnan(lin.params["kc"])


def test_plate_regression_one_width_warns():
    z = np.linspace(0.005, 0.04, 6)
    plates = inv.PlateCurves.create(0.05, z, (TRUTH["kc"] / 0.05 + TRUTH["kphi"])
                                    * z ** TRUTH["n"])
    kc, kphi, n, r2, warnings = inv.plate_regression(plates)
    assert n == pytest.approx(TRUTH["n"], rel=1e-12) and math.isnan(kc) and math.isnan(kphi)
    assert "two or more widths" in warnings[0]
