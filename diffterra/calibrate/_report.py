"""A calibration's outputs: report.md with its plots, results.json and the observations
as CSV (the format of `python -m diffterra.invert --data`)."""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time

import numpy as np

from ._pipeline import TABLE3, _observations, solved_rows
from ._plan import _command

_ON_EDGE = re.compile(r"^(.+?) sits on the edge of its range \((.*)\): the data pulls it outside")


def _short_warning(text):
    """A fit warning for a table cell: "a0 + a1 on its edge (a0 + a1 ≤ 1)" for the bound
    warning (its explanation is the same for every parameter), the others as they are."""
    m = _ON_EDGE.match(text)
    return f"{m.group(1)} on its edge ({m.group(2)})" if m else text

__all__ = ["write_outputs"]


def _simulated_breadth_mm(plan) -> float:
    """The 3D bin's breadth [mm] as the wheel runs of `plan` simulate the paper's 570 mm."""
    from ..sph import wheel_bin_breadth
    from ..sph._scenes import WHEEL_BIN_BREADTH

    return round(1e3 * wheel_bin_breadth(WHEEL_BIN_BREADTH, plan["wheel_spacing"]), 1)


def _fmt(x, digits=3):
    return "n/a" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}g}"


def _plots(result, out_dir):
    """The report's figures (PNG file names); none without matplotlib (the `plot` extra)."""
    from .._optional import available

    if not available("matplotlib"):
        print("figures not written: they need matplotlib (pip install 'diffterra[plot]')",
              file=sys.stderr)
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import diffterra as dt

    from ..presets import PAPER_WHEEL

    rows, held = result.wheel, result.heldout
    models = result.models
    slips = np.linspace(0.05, 0.45, 41)
    files = []
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, q, label in zip(axes, ("drawbar_pull_N", "torque_Nm", "sinkage_m"),
                            ("drawbar pull [N]", "torque [N·m]", "sinkage [m]")):
        for load, colour in zip(sorted({r["load_N"] for r in rows + held}), "bgrcmy"):
            sel = [r for r in rows if r["load_N"] == load]
            ax.plot([r["slip"] for r in sel], [r[q] for r in sel], "o", color=colour,
                    label=f"SPH {load:.0f} N (fit)")
            hsel = [r for r in held if r["load_N"] == load]
            ax.plot([r["slip"] for r in hsel], [r[q] for r in hsel], "s", mfc="none",
                    color=colour, label=f"SPH {load:.0f} N (held out)")
            for (name, style) in (("joint", "-"), ("linear", "--"), (TABLE3, ":")):
                if name not in models["direct"]:
                    continue
                soil, angles = models["direct"][name]
                try:
                    sol = dt.solve(PAPER_WHEEL, soil, angles, load, slips, throw=False)
                    key = {"drawbar_pull_N": "drawbar_pull", "torque_Nm": "torque",
                           "sinkage_m": "sinkage"}[q]
                    y = np.where(np.asarray(sol.converged), np.asarray(getattr(sol, key)), np.nan)
                    ax.plot(slips, y, style, color=colour, lw=1,
                            label=f"{name} fit {load:.0f} N")
                except ValueError:
                    pass
        ax.set_xlabel("slip [-]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    fig.suptitle("Traction–slip: SPH (points) and Bekker–Wong with the fitted parameters "
                 "(lines: joint —, linear – –, joint with Table 3 kc, kφ, n ···; direct "
                 "angles)")
    fig.tight_layout()
    files.append("traction_slip.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, a in zip(axes, "fmr"):
        ax.plot([r["slip"] for r in rows], [r[f"theta_{a}_deg"] for r in rows], "o",
                label="direct")
        if result.plan["image"]:
            ax.plot([r["slip"] for r in rows], [r[f"image_theta_{a}_deg"] for r in rows], "x",
                    label="image path")
        ax.set_xlabel("slip [-]")
        ax.set_ylabel(f"θ{a} [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("Contact angles of the SPH runs: direct (rim contact forces) and image path")
    fig.tight_layout()
    files.append("angles.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    keys = list(result.errors)
    solved = solved_rows(result.errors)
    x = np.arange(len(keys))
    for i, (q, label) in enumerate((("drawbar_pull_N", "drawbar pull"), ("torque_Nm", "torque"),
                                    ("sinkage_m", "sinkage"))):
        vals = [100 * result.summary[k][q] if solved[k][0] else 0.0 for k in keys]
        ax.bar(x + (i - 1) * 0.25, vals, 0.25, label=label)
    ax.set_xticks(x, [k if solved[k][0] == solved[k][1] else f"{k}\n({solved[k][0]} of "
                      f"{solved[k][1]} solved)" for k in keys], rotation=20, ha="right")
    ax.set_ylabel("mean relative error at held-out conditions [%]")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    files.append("errors.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)
    return files


def _report(result, plots):
    plan, bev = result.plan, result.bevameter
    cols = ["a0", "a1", "b0", "kc", "kphi", "n"]
    cols += [k for k in plan["free"].split(",") if k not in cols]
    lines = [f"# Virtual calibration: {plan['soil']}{' (quick)' if plan['quick'] else ''}", "",
             f"Generated by `{_command(plan)}"
             + "".join(f" {a}" for a in (["--summaries", *result.summaries]
                                          if result.summaries else [])) + "` "
             f"on {time.strftime('%Y-%m-%d')}. SI units; angles in degrees.", "",
             "## 1. Lab parameters → Drucker–Prager", "",
             "Lab (paper Table 3): c = {lab_c_Pa:.4g} Pa, φ = {lab_phi_deg:.3g}°. The SPH soil's "
             "c, φ below are the plane-strain (Lode angle 0) strength of the paper's simulated "
             "Abaqus cone (Table 2, eqs. 21–23), or the lab values for a `-lab` soil "
             "(`diffterra/sph/_material.py`).".format(**result.lab)
             + (" Compaction cap (assumed, not the paper's soil): p_c0 = {cap_pressure_Pa:.4g} "
                "Pa, λ* = {compression_index:.3g}.".format(**result.lab)
                if result.lab.get("cap_pressure_Pa", 0) > 0 else ""), "",
             "| E [Pa] | ν | ρ [kg/m³] | c [Pa] | φ [deg] |", "|---:|---:|---:|---:|---:|",
             "| {E_Pa:.4g} | {poisson:.3g} | {density_kg_m3:.4g} | {c_Pa:.4g} | {phi_deg:.3g} |"
             .format(**result.lab), "",
             f"Plane-strain DP (solver, ψ = 0): {result.lab['plane_strain_dp']}; Abaqus form "
             f"(paper Table 2): {result.lab['abaqus_dp']}.", "",
             "## 2. Virtual bevameter (SPH strip plates)", "",
             "| plate width [m] | particles | k [Pa/mⁿ] | n | R² (log–log) | wall [s] |",
             "|---:|---:|---:|---:|---:|---:|"]
    for r in bev["runs"]:
        lines.append(f"| {r['plate_width_m']:g} | {r['particles']} | {_fmt(r['k_Pa_per_m_n'])} "
                     f"| {_fmt(r['n'])} | {_fmt(r['r2'])} | {r['wall_s']:.0f} |")
    lines += ["", f"Bekker regression over both widths: kc = {_fmt(bev['kc'])} N/m^(n+1), "
              f"kφ = {_fmt(bev['kphi'])} N/m^(n+2), n = {_fmt(bev['n'])}, "
              f"smallest R² {_fmt(bev['r2_min'])}.", "",
              "Why strip plates in plane strain: two widths separate kc from kφ (eq. 1 with "
              "b the plate's smaller dimension), and a long strip is in plane strain by "
              "construction (the soil under it flows out to both sides within the section), "
              "so it needs no third dimension; the paper's plates were circular (radii 35 "
              "and 50 mm), for which eq. 1 takes b as the radius. The SPH soil is "
              "perfectly plastic (Drucker–Prager without hardening): its pressure levels off "
              "at the bearing capacity instead of growing as k zⁿ, so the plate fit reads "
              "the early, rising part of each curve (after one particle spacing of seating). "
              "The paper measured kc, kφ, n on the real clay; the joint fit is also reported "
              "with those (Table 3) held fixed.", "",
              "## 3. Virtual single-wheel tests", "",
              (f"3D: half the paper's 570 × 300 mm bin ({_simulated_breadth_mm(plan):g} mm "
               "across as simulated: the half in whole rows of dx, `sph.wheel_bin_breadth`) "
               "against a free-slip symmetry plane at the wheel's mid-plane, rough side walls, "
               if plan.get("dim", 2) == 3 else "2D plane strain, ")
              + f"dx = {1e3 * plan['wheel_spacing']:g} mm"
              + (", float32" if plan.get("float32") else ", float64")
              + f", {plan['wheel_travel']:g} m of travel at {plan['wheel_speed']:g} m/s, "
              f"{plan['wheel_frames']} frames"
              + (f" (a run not steady is rerun with 0.5 m more, frames in proportion, up to "
                 f"{plan['wheel_max_travel']:g} m: the travel column)"
                 if (plan.get("wheel_max_travel") or 0) > plan["wheel_travel"] else "")
              + f", angles over the last {plan['wheel_snapshots']}.",
              "",
              "| load [N] | slip | sinkage [mm] | drawbar pull [N] | torque [N·m] | Fz [N] | "
              "θf / θm / θr direct | θf / θm / θr image | steady | travel [m] | "
              "end wall moved [mm] |",
              "|---:|---:|---:|---:|---:|---:|---|---|---|---:|---:|"]
    for r in result.wheel + result.heldout:
        img = " / ".join(_fmt(r.get(f"image_theta_{a}_deg"), 3) for a in "fmr") \
            if "image_theta_f_deg" in r else "—"
        held = " (held out)" if r in result.heldout else ""
        lines.append(f"| {r['load_N']:.0f}{held} | {r['slip']:g} | {1e3 * r['sinkage_m']:.1f} "
                     f"| {r['drawbar_pull_N']:.0f} | {r['torque_Nm']:.0f} | "
                     f"{r['vertical_force_N']:.0f} | "
                     + " / ".join(_fmt(r[f"theta_{a}_deg"], 3) for a in "fmr")
                     + f" | {img} | {'yes' if r['steady'] else 'no'} | "
                     f"{_fmt(r.get('travel_m'), 2)} | "
                     f"{1e3 * r['end_wall_displacement_m']:.1f} |")
    if result.image_vs_direct:
        e = result.image_vs_direct
        lines += ["", f"Image path against direct extraction (mean |Δ| over the runs): θf "
                  f"{e['theta_f_deg']:.2f}°, θm {e['theta_m_deg']:.2f}°, θr "
                  f"{e['theta_r_deg']:.2f}°; frames rejected {e['frames_rejected']}/"
                  f"{e['frames']}. θm against its direct counterpart in the field the image "
                  f"shows (centroid of the top 1/12 of the soil's radial stress at the rim): "
                  f"{e['theta_m_deg_vs_field']:.2f}°. A run mean over "
                  f"{result.plan['wheel_snapshots']} frames; θm and θr scatter 2–8° from "
                  "frame to frame in both paths (benchmarks/results/frames.md: the gaps against "
                  "the number of frames averaged)."]
    lines += ["", "End wall moved: the largest displacement of the soil within r/2 of the bin's "
              "far wall; well below dx (20 mm at the default) means the bow wave did not reach "
              "it.",
              "", "## 4. Inversion", "",
              f"Joint fit: free {', '.join(plan['free'].split(','))}"
              + "".join(f"; fixed {what}" for p, what in (
                  ("c", "c (lab)"), ("phi", "φ (lab)"), ("K", "K (the paper's Table 3)"))
                  if p not in plan["free"].split(",")) + f". {TABLE3}: the joint fit with "
              "the paper's Table 3 kc, kφ, n held fixed (the real clay's plate tests) and "
              "the rest of its free set fitted. Residual scales (one observation's "
              "uncertainty): "
              + (", ".join(f"{k} {v:.3g}" for k, v in result.scales.items())
                 + " (the root mean square of the runs' standard errors, "
                 "`sph.WheelRun.uncertainty`), the plates 1 %" if result.scales else
                 "the defaults (1 % of each value, 0.5° for angles: the runs carry no "
                 "standard errors)")
              + "; reduced χ² relative to them in the notes.", "",
              "| angles | method | " + " | ".join(cols) + " | notes |",
              "|---|---|" + "---:|" * len(cols) + "---|"]
    for angles, by in result.fits.items():
        for method, f in by.items():
            p = f["params"]
            se = f.get("stderr", {})
            cell = lambda k: _fmt(p.get(k)) + (f" ± {_fmt(se[k], 2)}" if k in se else "")  # noqa
            note = "; ".join(([f"reduced χ² {f['reduced_chi2']:.3g}"]
                              if "reduced_chi2" in f else [])
                             + [_short_warning(w) for w in f.get("warnings", [])])[:240]
            lines.append(f"| {angles} | {method} | " + " | ".join(cell(k) for k in cols)
                         + f" | {note} |")
    lines += ["", "## 5. Held-out prediction (Bekker–Wong with each parameter set vs fresh SPH "
              "runs)", "", "Mean relative error |model − SPH| / |SPH| over "
              + ", ".join(f"{r['load_N']:.0f} N / s = {r['slip']:g}" for r in result.heldout)
              + "; in-sample: the same parameter set at the fitted grid (the runs of section 3 "
              "without the held-out ones), the floor the held-out error cannot beat unless "
              "the model form fits the SPH wheel. |ΔDP| / W: the drawbar-pull error over the "
              "load (the error of the pull coefficient DP/W; the relative pull error blows up "
              "where the pull crosses zero):", "",
              "| parameter set | drawbar pull | torque | sinkage | \\|ΔDP\\| / W | in-sample: "
              "drawbar pull | torque | sinkage | \\|ΔDP\\| / W |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    pct = lambda v: "n/a" if not math.isfinite(v) else f"{100 * v:.1f} %"  # noqa: E731
    quantities = ("drawbar_pull_N", "torque_Nm", "sinkage_m", "drawbar_pull_per_load")
    solved = solved_rows(result.errors)
    fit_solved = solved_rows(result.fit_errors)

    def cells(means, count):
        of = f" ({count[0]} of {count[1]})" if count and count[0] < count[1] else ""
        return [pct(means.get(q, math.nan)) + of for q in quantities]

    for k, s in result.summary.items():
        lines.append(f"| {k} | " + " | ".join(cells(s, solved.get(k)) + cells(
            result.fit_summary.get(k, {}), fit_solved.get(k))) + " |")
    floor = result.noise_floor or {}
    if floor.get("heldout") and floor.get("fit"):
        lines.append("| the runs' own noise (a perfect model's expected error) | "
                     + " | ".join(pct(floor["heldout"][q]) for q in quantities) + " | "
                     + " | ".join(pct(floor["fit"][q]) for q in quantities) + " |")
        lines += ["", "The last row: √(2/π)·SE/|value| averaged over the rows, the mean "
                  "error a model equal to the runs' true means would show given the steady "
                  "means' standard errors (`calibrate.noise_floor`); no parameter set can be "
                  "expected to beat it."]
    if any(c[0] < c[1] for c in (*solved.values(), *fit_solved.values())):
        lines += ["", "(k of n): the mean over the k rows at which Bekker–Wong with that "
                  "parameter set has a solution; at the other rows of the n no sinkage carries "
                  "the load (`dt.solve` not converged) or the parameters leave the model's "
                  "domain: n/a with k = 0."]
    lines += ["", "## Timing [s]", "", "| stage | wall |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in result.timing_s.items()]
    lines += ["", "(The stage rows are this call's wall time, where cached SPH runs only load; "
              "sph_compute_* are the SPH runs' own wall times, summed; per run in "
              "results.json.)", ""]
    lines += [f"![{p}]({p})" for p in plots]
    return "\n".join(lines) + "\n"


def write_outputs(result, out_dir):
    """report.md, results.json, observations_{direct,image}.csv, heldout.csv, plates.csv, PNGs."""
    import inverse

    os.makedirs(out_dir, exist_ok=True)
    for angles, obs in result.observations.items():
        inverse.write_observations(os.path.join(out_dir, f"observations_{angles}.csv"), obs)
    inverse.write_plates(os.path.join(out_dir, "plates.csv"), result.plates)
    held = _observations(result.heldout, "direct")
    inverse.write_observations(os.path.join(out_dir, "heldout.csv"), held)
    plots = _plots(result, out_dir)
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(result.to_dict(), f, indent=1)
    with open(os.path.join(out_dir, "report.md"), "w") as f:
        f.write(_report(result, plots))
