"""Forces and solved sinkage against the independent SciPy reference (quad + brentq)."""

import warnings

import numpy as np
import pytest
from cases import hard_cases, preset_cases

import diffterra as dt
from diffterra._validation import scipy_reference as ref

CASES = preset_cases() + hard_cases()
IDS = [c[0] for c in CASES]
# θm = θf makes σ vanish on the whole arc (eq. 9), so only shear carries load: no root at 5 kN
SOLVABLE = [c for c in CASES if c[0] != "thm=thf"]


def rel_err(value, reference, floor=0.0):
    return abs(float(value) - reference) / max(abs(reference), floor)


@pytest.fixture(autouse=True)
def _quiet_quad():
    with warnings.catch_warnings():
        # QUADPACK warns that 1e-13 cannot be certified near round-off; its error is still
        # far below the 1e-9 tested here (checked against 1e-11 runs in test_reference_self).
        warnings.simplefilter("ignore")
        yield


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_forces_at_fixed_sinkage(case):
    _, wheel, soil, angles, load, slip = case
    p = ref.params(wheel, soil, angles)
    for z in (0.3 * 0.02, 0.05, 0.15):
        fx, fz, t = ref.forces(z, slip, *p)
        out = dt.forces(wheel, soil, angles, sinkage=z, slip=slip)
        # Fx can pass through zero (it is a difference of thrust and resistance), so it is
        # compared relative to max(|Fx|, 1e-6 Fz); Fz and T relative to themselves.
        assert rel_err(out.drawbar_pull, fx, 1e-6 * abs(fz)) <= 1e-9
        assert rel_err(out.vertical_force, fz) <= 1e-9
        assert rel_err(out.torque, t, 1e-6 * abs(fz) * wheel.radius) <= 1e-9


@pytest.mark.parametrize("case", SOLVABLE, ids=[c[0] for c in SOLVABLE])
def test_solved_sinkage(case):
    _, wheel, soil, angles, load, slip = case
    z, fx, fz, t = ref.solve(load, slip, *ref.params(wheel, soil, angles))
    sol = dt.solve(wheel, soil, angles, load=load, slip=slip)
    assert bool(sol.converged)
    assert abs(float(sol.vertical_force) - load) <= 1e-10 * load
    assert abs(float(sol.residual)) <= 1e-10 * load
    assert rel_err(sol.sinkage, z) <= 1e-9
    assert rel_err(sol.drawbar_pull, fx, 1e-6 * load) <= 1e-9
    assert rel_err(sol.torque, t, 1e-6 * load * wheel.radius) <= 1e-9
    p = ref.params(wheel, soil, angles)
    tf, tm, tr = ref.angles(z, wheel.radius, *p[8:], slip)
    assert rel_err(sol.theta_f, tf) <= 1e-9
    assert rel_err(sol.theta_m, tm, 1e-9 * tf) <= 1e-9
    assert rel_err(sol.theta_r, tr, 1e-9 * tf) <= 1e-9


def test_limits_are_continuous(paper):
    """θm → θf and θm → θr: the zero-width piece is skipped and the forces are continuous.

    Approaching θm = θf the rear stress scales like (θf − θm)^n, and approaching θm = θr
    (b0 = 0) the rear piece's width vanishes linearly: the gaps must shrink at those rates.
    """
    wheel, soil, _ = paper
    z, s, n = 0.06, 0.2, float(soil.n)
    eps = np.array([1e-4, 1e-6, 1e-8])
    for limit, near, order in (
        (lambda: dt.ContactAngles(1.0, 0.0, -0.4, 0.0),
         lambda e: dt.ContactAngles(1.0 - e, 0.0, -0.4, 0.0), n),
        (lambda: dt.ContactAngles(0.0, 0.0, 0.0, 0.0),
         lambda e: dt.ContactAngles(e, 0.0, 0.0, 0.0), 1.0),
    ):
        lim = dt.forces(wheel, soil, limit(), z, s)
        for f in ("drawbar_pull", "vertical_force", "torque"):
            a = float(getattr(lim, f))
            assert np.isfinite(a)
            gaps = np.array([abs(float(getattr(dt.forces(wheel, soil, near(e), z, s), f)) - a)
                             for e in eps])
            rates = np.log(gaps[:-1] / gaps[1:]) / np.log(eps[:-1] / eps[1:])
            assert np.all(np.abs(rates - order) < 0.1), (f, rates)


def test_reference_self_consistent(paper):
    """The reference's own quadrature error is far below the tested tolerance."""
    wheel, soil, angles = paper
    p = ref.params(wheel, soil, angles)
    a = np.array(ref.forces(0.06, 0.3, *p, epsrel=1e-13))
    b = np.array(ref.forces(0.06, 0.3, *p, epsrel=1e-11))
    assert np.max(np.abs(a - b) / np.abs(a)) < 1e-10


def test_stress_distribution_against_reference(paper):
    wheel, soil, angles = paper
    z, s = 0.06, 0.25
    p = ref.params(wheel, soil, angles)
    tf, tm, tr = ref.angles(z, wheel.radius, *p[8:], s)
    theta = np.linspace(tr - 0.05, tf + 0.05, 41)
    sigma, tau = dt.contact_stresses(wheel, soil, angles, z, s, theta)
    for th, sg, ta in zip(theta, np.asarray(sigma), np.asarray(tau)):
        if tr <= th <= tf:
            rs, rt = ref.stresses(th, z, s, *p)
        else:
            rs, rt = 0.0, 0.0
        assert abs(sg - rs) <= 1e-9 * max(abs(rs), 1.0)
        assert abs(ta - rt) <= 1e-9 * max(abs(rt), 1.0)
    # the peak of σ sits at θm
    assert abs(theta[np.argmax(sigma)] - tm) <= (theta[1] - theta[0])


def test_two_shear_sign_changes():
    """Deep sinkage, long rear arc and skid: j changes sign twice on the arc (positive →
    negative → positive); both kinks are split out and the forces still meet 1e-9."""
    wheel = dt.Wheel(0.4154, 0.285)
    soil = dt.Soil(-51e3, 1886.6e3, 0.2, 4.1e3, 0.30543, 0.011)
    angles = dt.ContactAngles(0.1, 0.0, -0.9, 0.0)
    z, s = 0.3, -0.2
    fx, fz, t = ref.forces(z, s, *ref.params(wheel, soil, angles))
    out = dt.forces(wheel, soil, angles, sinkage=z, slip=s)
    assert rel_err(out.drawbar_pull, fx) <= 1e-9
    assert rel_err(out.vertical_force, fz) <= 1e-9
    assert rel_err(out.torque, t) <= 1e-9
