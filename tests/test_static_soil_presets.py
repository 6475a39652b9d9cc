"""Eq. 13 static sinkage, eqs. 21–24 soil conversions, presets against the paper's numbers."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest
from scipy import integrate

import diffterra as dt
import diffterra.presets as P
import diffterra.soil as S

# a copy of shared/reference/paper_tables.json (the paper's tables, transcribed), so the
# tests run from any checkout
TABLES = os.path.join(os.path.dirname(__file__), "data", "paper_tables.json")


def bekker_parabolic_load(z0, wheel, soil):
    """W = b ∫ k z(x)^n dx under the parabolic rim z(x) = z0 − x²/(2r), x in [−0, √(2 r z0)]."""
    k = soil.kc / wheel.width + soil.kphi
    x_max = math.sqrt(2 * wheel.radius * z0)
    val, _ = integrate.quad(lambda x: (z0 - x * x / (2 * wheel.radius)) ** soil.n, 0.0, x_max,
                            epsabs=0, epsrel=1e-13)
    return wheel.width * k * val


def test_static_sinkage_formula_exact_for_n1(paper):
    """For n = 1 the (1 − u²)^n ≈ 1 − n u² step is exact: eq. 13 inverts the parabolic integral."""
    wheel, soil, _ = paper
    soil1 = dataclasses.replace(soil, n=1.0)
    for load in (500.0, 5000.0, 20000.0):
        z0 = float(dt.static_sinkage(wheel, soil1, load))
        assert bekker_parabolic_load(z0, wheel, soil1) == pytest.approx(load, rel=1e-12)


def test_static_sinkage_formula_closed_form(paper):
    """Eq. 13 equals W = b k √(2r) z0^(n+1/2) (3 − n)/3 for every n (its own definition)."""
    wheel, soil, _ = paper
    for n in (0.3, 0.92, 1.25):
        s = dataclasses.replace(soil, n=n)
        z0 = float(dt.static_sinkage(wheel, s, 5000.0))
        k = s.kc / wheel.width + s.kphi
        w = wheel.width * k * math.sqrt(2 * wheel.radius) * z0 ** (n + 0.5) * (3 - n) / 3
        assert w == pytest.approx(5000.0, rel=1e-12)
        # eq. 13 replaces ∫_0^1 (1 − u²)^n du = √π Γ(n+1) / (2 Γ(n+3/2)) by (3 − n)/3
        exact = bekker_parabolic_load(z0, wheel, s)
        beta = math.sqrt(math.pi) * math.gamma(n + 1) / (2 * math.gamma(n + 1.5))
        assert exact / 5000.0 == pytest.approx(beta / ((3 - n) / 3), rel=1e-10)


def test_static_vs_full_solve_without_shear(paper):
    """With τ = 0 and σ on the front arc only, the full solve differs from eq. 13 only by the
    circle-vs-parabola rim: the gap shrinks like z/r (n = 1)."""
    wheel, soil, _ = paper
    no_shear = dataclasses.replace(soil, n=1.0, c=0.0, phi=0.0)
    front_only = dt.ContactAngles(0.0, 0.0, 0.0, 0.0)
    gaps = []
    for load in (50.0, 500.0, 5000.0):
        z0 = float(dt.static_sinkage(wheel, no_shear, load))
        z = float(dt.solve(wheel, no_shear, front_only, load, 0.2).sinkage)
        gaps.append(abs(z / z0 - 1))
        assert gaps[-1] < 0.05
    assert gaps[0] < gaps[1] < gaps[2]


def test_table2_follows_from_table3():
    tables = json.load(open(TABLES))
    for t2, t3 in zip(tables["table2_drucker_prager"], tables["table3_bekker_wong"]):
        dp = S.abaqus_drucker_prager(t3["c_kPa"] * 1e3, math.radians(t3["phi_deg"]))
        assert math.degrees(float(dp.beta)) == pytest.approx(t2["beta_deg"], rel=0.01)
        assert float(dp.yield_stress) / 1e3 == pytest.approx(t2["yield_stress_kPa"], rel=0.01)
        assert float(dp.flow_stress_ratio) == pytest.approx(t2["Kt"], rel=0.01)


def test_plane_strain_dp_matches_mohr_coulomb():
    """Bui et al. (2008): with associated flow and plane strain (dε2 = 0), Drucker–Prager with
    (α_φ, k_c) yields exactly on Mohr–Coulomb's failure states."""
    from scipy import optimize

    c, phi = 4.1e3, math.radians(17.5)
    dp = S.plane_strain_drucker_prager(c, phi)
    alpha, k = float(dp.alpha_phi), float(dp.k_c)

    def invariants(s1, s2, s3):
        i1 = s1 + s2 + s3
        m = i1 / 3
        sq_j2 = math.sqrt(0.5 * ((s1 - m) ** 2 + (s2 - m) ** 2 + (s3 - m) ** 2))
        return i1, sq_j2, s2 - m

    for s3 in (-10e3, -50e3, -100e3):  # tension positive; σ3 the most compressive
        s1 = (2 * c * math.cos(phi) + s3 * (1 - math.sin(phi))) / (1 + math.sin(phi))

        def plane_strain(s2):  # associated flow: ∂f/∂σ2 = α + s2_dev / (2√J2) = 0
            _, sq_j2, dev2 = invariants(s1, s2, s3)
            return alpha + dev2 / (2 * sq_j2)

        s2 = optimize.brentq(plane_strain, s3 + 1e-9, s1 - 1e-9, xtol=1e-12)
        i1, sq_j2, _ = invariants(s1, s2, s3)
        assert abs(alpha * i1 + sq_j2 - k) < 1e-9 * abs(s3)


def test_non_dilatant_match_and_abaqus_cone_in_plane_strain():
    """Non-dilatant plane-strain flow has s2 = 0 (σ2 the mean of σ1, σ3): the ψ = 0 match
    yields exactly on Mohr–Coulomb there; and the Mohr–Coulomb equivalent of the paper's Abaqus
    cone (Table 2 as printed) satisfies Abaqus's full yield function t − p tan β − d = 0 at
    those states, with the 2/√3 strength ratio to the lab soil (Table 3) within Table 2's
    rounding."""
    tables = json.load(open(TABLES))
    for t2, t3 in zip(tables["table2_drucker_prager"], tables["table3_bekker_wong"]):
        c_lab, phi_lab = t3["c_kPa"] * 1e3, math.radians(t3["phi_deg"])
        beta, kt, s0 = math.radians(t2["beta_deg"]), t2["Kt"], t2["yield_stress_kPa"] * 1e3
        ab = S.AbaqusDruckerPrager(beta=beta, flow_stress_ratio=kt, yield_stress=s0)
        c, phi = (float(v) for v in S.abaqus_plane_strain_mohr_coulomb(ab))
        ratio = 2 / math.sqrt(3)
        assert math.sin(phi) == pytest.approx(ratio * math.sin(phi_lab), rel=0.02)
        assert c * math.cos(phi) == pytest.approx(ratio * c_lab * math.cos(phi_lab), rel=0.02)
        dp = S.plane_strain_drucker_prager(c, phi, flow="non-dilatant")
        for s3 in (-10e3, -50e3, -100e3):  # tension positive; σ3 the most compressive
            s1 = (2 * c * math.cos(phi) + s3 * (1 - math.sin(phi))) / (1 + math.sin(phi))
            s2 = 0.5 * (s1 + s3)
            i1 = s1 + s2 + s3
            m = i1 / 3
            dev = np.array([s1, s2, s3]) - m
            sq_j2 = math.sqrt(0.5 * float(dev @ dev))
            assert abs(float(dp.alpha_phi) * i1 + sq_j2 - float(dp.k_c)) < 1e-9 * abs(s3)
            # Abaqus, from its definitions: q Mises, r from the third invariant, p pressure
            q = math.sqrt(3) * sq_j2
            r = np.cbrt(13.5 * float(np.prod(dev)))
            t = 0.5 * q * (1 + 1 / kt - (1 - 1 / kt) * (r / q) ** 3)
            d = (1 - math.tan(beta) / 3) * s0
            assert abs(t - (-m) * math.tan(beta) - d) < 1e-9 * abs(s3)
    with pytest.raises(ValueError, match="flow"):
        S.plane_strain_drucker_prager(c_lab, phi_lab, flow="dilatant")


def test_eq24_against_hooke():
    """E = Es(1 − 2ν²/(1 − ν)) equals the oedometric relation from Lamé constants."""
    for e, nu in ((4.3e6, 0.44), (3.3e6, 0.43), (10e6, 0.3)):
        lam = e * nu / ((1 + nu) * (1 - 2 * nu))
        mu = e / (2 * (1 + nu))
        es = lam + 2 * mu  # constrained (oedometric) modulus
        assert float(S.elastic_modulus(es, nu)) == pytest.approx(e, rel=1e-12)
        assert float(S.compression_modulus(e, nu)) == pytest.approx(es, rel=1e-12)


def test_presets_units_and_paper_angles():
    tables = json.load(open(TABLES))
    for t3, soil in zip(tables["table3_bekker_wong"], (P.CLAY_W15, P.CLAY_W20)):
        assert soil.kphi == pytest.approx(1000 * t3["kphi_printed"])
        assert soil.kc == pytest.approx(1000 * t3["kc_printed"])
        assert soil.c == pytest.approx(1000 * t3["c_kPa"])
        assert soil.phi == pytest.approx(math.radians(t3["phi_deg"]))
    for row in tables["table4_identified_angles"]:
        a = P.paper_angles(f"clay-w{row['moisture_pct']}", row["load_N"])
        assert (a.a0, a.a1, a.b0, a.b1) == (row["a0"], row["a1"], row["b0"], row["b1"])
    lo_f, hi_f = tables["reported_ranges"]["entry_angle_deg_20pct"]
    lo_m, hi_m = tables["reported_ranges"]["max_stress_angle_deg_20pct"]
    slips = np.array(P.PAPER_SLIPS)
    sol = dt.solve(P.PAPER_WHEEL, P.CLAY_W20, P.paper_angles("clay-w20", 5000.0), 5000.0, slips)
    tf, tm = np.degrees(sol.theta_f), np.degrees(sol.theta_m)
    assert np.all((tf >= lo_f) & (tf <= hi_f)), tf
    assert np.all((tm >= lo_m) & (tm <= hi_m)), tm
    assert np.all(np.diff(tf) > 0) and np.all(np.diff(tm) > 0)  # both grow with slip


def test_preset_lookup_rejects_unknown_names():
    with pytest.raises(ValueError, match="unknown soil preset"):
        P.soil("peat")
    with pytest.raises(ValueError, match="Table 4"):
        P.paper_angles("clay-w20", 6000.0)


def test_one_registry_names_each_soil_once_with_both_parameter_sets():
    """`presets.PRESETS` joins the Bekker–Wong and SPH presets by name: `SOILS` and
    `sph.SPH_SOILS` are its halves, and a name in both means one soil: its SPH set is the
    paper's Abaqus cone (eqs. 21–23) of the Bekker–Wong set's c, φ seen in plane-strain flow,
    with that set's Kt (eq. 21) and Table 2's E, ν. The SPH rig's dry sand (Bui et al.'s
    column, c 0, φ 22°) and Wong's `dry-sand` (c 1.04 kPa, φ 28°) once shared a name: that
    would fail here."""
    from diffterra import sph
    from diffterra.soil import abaqus_drucker_prager, abaqus_plane_strain_mohr_coulomb

    assert {n: p.bekker_wong for n, p in P.PRESETS.items() if p.bekker_wong} == P.SOILS
    assert {n: p.sph for n, p in P.PRESETS.items() if p.sph} == sph.SPH_SOILS
    both = [n for n, p in P.PRESETS.items() if p.bekker_wong and p.sph]
    assert both == ["clay-w15", "clay-w20"]
    table2 = {15: (4.3e6, 0.44, 0.859), 20: (3.3e6, 0.43, 0.82)}   # E, ν, Kt (Table 2)
    for name in both:
        bw, sp = P.preset(name).bekker_wong, P.preset(name).sph
        c, phi = abaqus_plane_strain_mohr_coulomb(abaqus_drucker_prager(bw.c, bw.phi))
        assert float(sp.c) == pytest.approx(float(c), abs=0.1)
        assert float(sp.phi) == pytest.approx(float(phi), abs=1e-6)
        e, nu, kt = table2[int(name[-2:])]
        assert (float(sp.E), float(sp.poisson)) == (e, nu)
        assert float(sp.flow_stress_ratio) == pytest.approx(kt, abs=0.005)
    with pytest.raises(ValueError, match="unknown soil 'mud'.*clay-w20"):
        P.preset("mud")
