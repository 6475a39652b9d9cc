"""Where the drawbar pull of the 3D SPH wheel comes from, against the fitted Bekker–Wong
model: thrust and compaction resistance of eq. 10 taken apart along the rim.

DP = r b ∫ τ cos θ dθ − r b ∫ σ sin θ dθ (eq. 10): the first integral is the thrust the rim's
shear gives, the second the resistance of the normal stress. For each 3D grid run in the
cache (the 3D plan's settings) the contact stresses across the tread, averaged over the kept
snapshots (`WheelRun`'s rim profiles from the contact forces), integrated bin by bin; as a
check the same profile's DP, torque T = r² b ∫ τ dθ and Fz = r b ∫ (σ cos θ + τ sin θ) dθ
beside the run's own means. The model: the paper's form fitted as in `bench_model_form.py`
(joint fit to the grid rows and the plates over the runs' standard errors), its σ(θ), τ(θ)
(`diffterra.contact_stresses`) integrated by the trapezoidal rule on 2001 points. The held-out
runs (the plan's `heldout`, not fitted) are taken apart too, with the pull a model would
predict if its thrust were the SPH wheel's and its resistance the fitted form's: how far a
perfect thrust term alone could bring the held-out pull error.

    python benchmarks/studies/bench_rim_budget.py [--cache DIR]
        [--plates diffterra/data/default_plates.csv] [--out benchmarks/results/rim_budget.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import RESULTS, commit_of, write_report  # noqa: E402

jax.config.update("jax_enable_x64", True)

import bench_model_form as form  # noqa: E402

import diffterra as dt  # noqa: E402
from diffterra import presets, sph  # noqa: E402
from diffterra.calibrate import _summaries, measured_scales, plan_for  # noqa: E402
from diffterra.presets import PAPER_WHEEL  # noqa: E402


def sph_budget(run):
    """(thrust, resistance, DP, T, Fz) [N, N, N, N·m, N] of `run`'s rim profile, averaged
    over its snapshots."""
    profiles = run._profiles()
    theta = np.radians(profiles[0].theta_deg)
    step = theta[1] - theta[0]
    sigma = np.mean([p.sigma_n for p in profiles], axis=0)
    tau = np.mean([p.tau for p in profiles], axis=0)
    r, b = run.radius, PAPER_WHEEL.width
    thrust = r * b * np.sum(tau * np.cos(theta)) * step
    resistance = r * b * np.sum(sigma * np.sin(theta)) * step
    torque = r * r * b * np.sum(tau) * step
    fz = r * b * np.sum(sigma * np.cos(theta) + tau * np.sin(theta)) * step
    return thrust, resistance, thrust - resistance, torque, fz


def model_budget(soil, angles, load, slip):
    """(thrust, resistance, DP, T, sinkage) [N, N, N, N·m, m] of the Bekker–Wong model."""
    sol = dt.solve(PAPER_WHEEL, soil, angles, load, slip)
    theta = np.linspace(float(sol.theta_r), float(sol.theta_f), 2001)
    sigma, tau = (np.asarray(a) for a in dt.contact_stresses(
        PAPER_WHEEL, soil, angles, sol.sinkage, slip, jnp.asarray(theta)))
    r, b = PAPER_WHEEL.radius, PAPER_WHEEL.width
    thrust = r * b * np.trapezoid(tau * np.cos(theta), theta)
    resistance = r * b * np.trapezoid(sigma * np.sin(theta), theta)
    return thrust, resistance, float(sol.drawbar_pull), float(sol.torque), float(sol.sinkage)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soil", default="clay-w20")
    ap.add_argument("--cache", default=sph.default_cache_dir())
    ap.add_argument("--grid", default=os.path.join(RESULTS, "wheel3d_grid.csv"))
    ap.add_argument("--plates", default=os.path.join(
        os.path.dirname(RESULTS), "..", "diffterra", "data", "default_plates.csv"))
    ap.add_argument("--out", default=os.path.join(RESULTS, "rim_budget.md"))
    args = ap.parse_args(argv)
    import inverse

    plan = plan_for(args.soil, dim=3)
    grid = list(_summaries.matching(_summaries.read_summaries(args.grid),
                                    _summaries.plan_settings(plan)).values())
    pc = inverse.read_plates(args.plates)
    plates = {"width": pc.width, "sinkage": pc.sinkage, "pressure": pc.pressure}
    paper = presets.soil("clay-w20" if "w20" in args.soil else "clay-w15")
    lab = sph.SPH_SOILS[args.soil]
    soil0 = dt.Soil(kc=paper.kc, kphi=paper.kphi, n=paper.n, c=float(lab.c),
                    phi=float(lab.phi), K=paper.K)
    f = form.fit(form.Variant.PAPER, grid, plates, measured_scales(grid), soil0,
                 [0.4, 0.1, 0.1, -3000.0, 1.5e5, 0.1, 0.0])
    a0, a1, b0, kc, kphi, n, _ = (float(v) for v in f["params"])
    soil = dt.Soil(kc=kc, kphi=kphi, n=n, c=soil0.c, phi=soil0.phi, K=soil0.K)
    angles = dt.ContactAngles(a0=a0, a1=a1, b0=b0, b1=0.0)

    def taken_apart(conditions):
        out = []
        for load, slip in conditions:
            run = sph.wheel_run(args.soil, load=load, slip=slip, cache_dir=args.cache,
                                **plan.wheel_settings())
            if not run.cached:
                sys.exit("a run was missing from the cache and has been run; re-run this "
                         "study")
            out.append((load, slip, run.summary, sph_budget(run),
                        model_budget(soil, angles, load, slip)))
            print(load, slip, out[-1][3], out[-1][4], flush=True)
        return out

    rows = taken_apart([(w, s) for w in plan.loads[::-1] for s in plan.slips[::-1]])
    held = taken_apart(plan.heldout)

    lines = ["# The drawbar pull taken apart: thrust and resistance along the rim, 3D SPH "
             "against Bekker–Wong", "",
             f"Generated by `python benchmarks/studies/bench_rim_budget.py` (commit "
             f"{commit_of(os.path.dirname(RESULTS))}) on {platform.machine()}, "
             f"{time.strftime('%Y-%m-%d')}, from the cached runs of the 3D plan ({args.soil}: "
             "the rows of `wheel3d_grid.md`) and the paper's form fitted to them as in "
             f"`model_form.md` (a0 {a0:.3g}, a1 {a1:.3g}, b0 {b0:.3g}, kc {kc:.4g}, "
             f"kφ {kphi:.4g}, n {n:.3g}; reduced χ² {f['chi2'] / f['dof']:.1f}). Thrust "
             "r b ∫ τ cos θ dθ, resistance r b ∫ σ sin θ dθ, DP their difference (eq. 10); SPH "
             "from the rim's contact stresses across the tread averaged over the 16 kept "
             "snapshots; the run's own means in brackets as the check of the profile.", "",
             "| condition | SPH thrust [N] | model thrust [N] | SPH resistance [N] | model "
             "resistance [N] | SPH DP: profile (run) [N] | model DP [N] | SPH T: profile "
             "(run) [N·m] | model T [N·m] | SPH Fz profile / W | sinkage SPH → model [mm] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for load, slip, s, (th, rs, dp, tq, fz), (mth, mrs, mdp, mtq, mz) in rows:
        lines.append(f"| {load:g} N / {slip:g} | {th:.0f} | {mth:.0f} | {rs:.0f} | {mrs:.0f} | "
                     f"{dp:.0f} ({s['drawbar_pull_N']:.0f}) | {mdp:.0f} | {tq:.0f} "
                     f"({s['torque_Nm']:.0f}) | {mtq:.0f} | {fz / load:.3f} | "
                     f"{1e3 * s['sinkage_m']:.1f} → {1e3 * mz:.1f} |")
    lines += ["", "Change from the highest to the lowest slip of each load (s = 0.4 → 0.1):", "",
              "| load | SPH thrust | model thrust | SPH resistance | model resistance | SPH "
              "sinkage | model sinkage |", "|---|---:|---:|---:|---:|---:|---:|"]
    for load in plan.loads[::-1]:
        sel = sorted((r for r in rows if r[0] == load), key=lambda r: -r[1])
        hi, lo = sel[0], sel[-1]
        pct = lambda a, b: f"{100 * (b / a - 1):+.0f} %"  # noqa: E731
        lines.append(f"| {load:g} N | {pct(hi[3][0], lo[3][0])} | {pct(hi[4][0], lo[4][0])} | "
                     f"{pct(hi[3][1], lo[3][1])} | {pct(hi[4][1], lo[4][1])} | "
                     f"{pct(hi[2]['sinkage_m'], lo[2]['sinkage_m'])} | "
                     f"{pct(hi[4][4], lo[4][4])} |")
    lines += ["", "Held-out runs (not fitted), and the pull of SPH thrust − model resistance:", "",
              "| condition | SPH thrust [N] | model thrust [N] | SPH resistance [N] | model "
              "resistance [N] | SPH DP (run) [N] | model DP [N] | SPH thrust − model "
              "resistance [N] |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    model_err, hybrid_err = [], []
    for load, slip, s, (th, rs, dp, _, _), (mth, mrs, mdp, _, _) in held:
        run_dp = s["drawbar_pull_N"]
        model_err.append(abs(mdp - run_dp) / abs(run_dp))
        hybrid_err.append(abs(th - mrs - run_dp) / abs(run_dp))
        lines.append(f"| {load:g} N / {slip:g} | {th:.0f} | {mth:.0f} | {rs:.0f} | {mrs:.0f} | "
                     f"{dp:.0f} ({run_dp:.0f}) | {mdp:.0f} ({100 * model_err[-1]:.0f} %) | "
                     f"{th - mrs:.0f} ({100 * hybrid_err[-1]:.0f} %) |")
    lines += ["", "Mean relative held-out pull error: the fitted form "
              f"{100 * np.mean(model_err):.0f} %, with the SPH wheel's own thrust in place "
              "of the form's "
              f"{100 * np.mean(hybrid_err):.0f} %."]
    write_report(lines, args.out)
    return rows


if __name__ == "__main__":
    main()
