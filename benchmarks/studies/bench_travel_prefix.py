"""Would a shorter default travel hold? The cached 3D runs at the defaults, judged on their
prefixes (speed against error: the steps of a run grow with its travel). A first look only:
a run of travel p is not the prefix (below); `bench_wheel3d.py --travel p` measures it.

    python benchmarks/studies/bench_travel_prefix.py [--conditions paper,heldout]
        [--prefixes 1.0,1.25] [--cache DIR] [--out benchmarks/results/wheel3d_travel_prefix.md]

Each condition's run at the 3D plan's settings (`calibrate.plan_for(soil, dim=3)`: the 3D
defaults, `sph.WHEEL_RUN_DEFAULTS[3]`, 1.5 m in 60 frames) is loaded from the run cache
(nothing runs: a condition whose run at the default travel is not cached is skipped, and so
is one whose run was not steady at it). The sinkage rule and the pull trend
(`bench_travel.judge`, the 3D rule's smoothing and shortest window) are applied to the frames
up to p, and the means over the prefix's window are set against the full run's steady
means, in % and in the full run's standard errors (`WheelRun.uncertainty`). The heap rule and
the contact angles need the snapshots, which the runs keep for their last 16 frames only:
they are not judged here. A run of travel p has the same time step, schedule and frame
spacing but not the same scene: its bin is shorter by 1.5 m − p (it ends the same distance
ahead of the wheel's last position, `sph._scenes.wheel_bin_length`), so the prefix is the
wheel p metres into the longer bin, 1.5 m − p further from its front wall, and the two part
as two runs of one condition do (float32 rounding) or more. Cost: the share of the full
run's simulated time (settling and the ω ramp included); a run of travel p also has fewer
particles.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from _report import RESULTS, commit_of, parse_conditions, wheel_run_cached, write_report  # noqa: E402,I001
from bench_travel import judge  # noqa: E402
from bench_wheel3d import HELDOUT_GRID, PAPER_GRID  # noqa: E402

from diffterra import sph  # noqa: E402
from diffterra.calibrate import plan_for  # noqa: E402
from diffterra.sph import _results, _runs, _scenes  # noqa: E402


def _conditions(text):
    named = {"paper": PAPER_GRID, "heldout": HELDOUT_GRID}
    return parse_conditions(",".join(named.get(t, t) for t in text.split(",")))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default="paper,heldout",
                    help="soil:load:slip triples, 'paper' and/or 'heldout' (comma separated)")
    ap.add_argument("--prefixes", default="1.0,1.25", help="travels judged [m]")
    ap.add_argument("--cache", default=sph.default_cache_dir())
    ap.add_argument("--out", default=os.path.join(RESULTS, "wheel3d_travel_prefix.md"))
    args = ap.parse_args(argv)
    prefixes = [float(p) for p in args.prefixes.split(",")]
    smooth, shortest = _results.STEADY_SMOOTH_TRAVEL[3], _results.STEADY_MIN_TRAVEL[3]

    rows, skipped = [], []
    for soil, load, slip in _conditions(args.conditions):
        settings = plan_for(soil, dim=3).wheel_settings()
        settings["max_travel"] = settings["travel"]          # the default travel's run only
        if not wheel_run_cached(soil, load, slip, args.cache, settings):
            skipped.append(f"{soil} {load:g} N / {slip:g} (not cached)")
            continue
        run = sph.wheel_run(soil, load=load, slip=slip, cache_dir=args.cache, **settings)
        if not run.summary["steady"]:
            skipped.append(f"{soil} {load:g} N / {slip:g} (not steady at "
                           f"{settings['travel']:g} m)")
            continue
        t_drive = _scenes.WHEEL_SETTLE_S + _runs._ramp(run.params)
        se = run.uncertainty()
        full = run.summary
        t_end_full = float(np.asarray(run.series["t"])[-1])
        for p in prefixes:
            t_end = t_drive + p / settings["speed"]
            j = judge(run.series, t_drive, load, t_end, smooth, shortest)
            rows.append(dict(
                soil=soil, load=load, slip=slip, travel=p, share=t_end / t_end_full, **j,
                d_sinkage=j["sinkage"] / full["sinkage_m"] - 1,
                z_sinkage=(j["sinkage"] - full["sinkage_m"]) / se["sinkage_se_m"],
                d_pull=(j["pull"] - full["drawbar_pull_N"]) / load,
                z_pull=(j["pull"] - full["drawbar_pull_N"]) / se["drawbar_pull_se_N"],
                d_torque=j["torque"] / full["torque_Nm"] - 1,
                z_torque=(j["torque"] - full["torque_Nm"]) / se["torque_se_Nm"]))
        print(f"{soil} {load:g} N / {slip:g}: " + ", ".join(
            f"{r['travel']:g} m {'steady' if r['steady'] else 'not steady'}"
            for r in rows[-len(prefixes):]), flush=True)

    d3 = sph.WHEEL_RUN_DEFAULTS[3]
    cmd = ("python benchmarks/studies/bench_travel_prefix.py"
           + (f" --conditions {args.conditions}" if args.conditions != "paper,heldout" else "")
           + (f" --prefixes {args.prefixes}" if args.prefixes != "1.0,1.25" else ""))
    lines = ["# 3D wheel: a shorter default travel, judged on the default runs' prefixes", "",
             f"Generated by `{cmd}` (commit {commit_of(os.path.dirname(HERE))}, solver "
             f"{sph.SOLVER_VERSION}) on {platform.machine()}, {os.cpu_count()} CPU cores, "
             f"{time.strftime('%Y-%m-%d')}, from the run cache (nothing ran). The runs: the 3D "
             f"defaults (dx {1e3 * d3.spacing:g} mm, {d3.speed:g} m/s, {d3.travel:g} m in "
             f"{d3.frames} frames, CFL {d3.cfl:g}, mass scaling × {d3.mass_scale:g}, float32). "
             "A prefix of travel p is the wheel p metres into the 1.5 m run's bin; a run of "
             "travel p has a bin shorter by 1.5 m − p (the same 1.04 m ahead of the wheel's "
             "last position) and parts from the prefix as two runs of one condition do, or "
             "more: the direct runs at 1.0 m are `wheel3d_travel1.md`. A prefix is judged by "
             "the sinkage rule and the pull "
             f"trend (|trend| ≤ {100 * _results.PULL_TREND_LIMIT:g} % of W per metre) with "
             f"the 3D rule's smoothing ({smooth:g} m) and shortest window ({shortest:g} m), "
             "its means over its own window against the full run's steady means: Δ in % (pull "
             "in % of W) and, in brackets, in the full run's standard errors. Not judged: the "
             "heap rule and the contact angles (they need the snapshots a run keeps for its "
             "last 16 frames). Cost: the share of the full run's steps.", "",
             "| condition | travel [m] | cost × full | sinkage rule | window [m] | pull trend ± "
             "SE [% W/m] | steady (sinkage + pull) | Δ sinkage | Δ pull / W | Δ torque |",
             "|---|---:|---:|---|---:|---:|---|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['soil']} {r['load']:g} N / {r['slip']:g} | {r['travel']:g} | "
            f"{r['share']:.2f} | {'yes' if r['sinkage_rule'] else 'no'} | "
            f"{r['window_m']:.2f} | {100 * r['trend']:+.1f} ± {100 * r['se']:.1f} | "
            f"{'yes' if r['steady'] else 'no'} | {100 * r['d_sinkage']:+.1f} % "
            f"({r['z_sinkage']:+.1f}) | {100 * r['d_pull']:+.2f} % ({r['z_pull']:+.1f}) | "
            f"{100 * r['d_torque']:+.1f} % ({r['z_torque']:+.1f}) |")
    lines += ["", "Over the conditions, per travel (mean ± its standard error over the "
              "conditions; |Δ| the largest):", "",
              "| travel [m] | cost × full | steady | Δ sinkage | Δ pull / W | Δ torque | "
              "largest |Δ| in standard errors (sinkage / pull / torque) |",
              "|---:|---:|---:|---:|---:|---:|---|"]
    for p in prefixes:
        sel = [r for r in rows if r["travel"] == p]
        if not sel:
            continue

        def ms(key, scale=100.0):
            v = scale * np.array([r[key] for r in sel])
            sem = v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
            return f"{v.mean():+.2f} ± {sem:.2f}"

        big = " / ".join(f"{max(abs(r[k]) for r in sel):.1f}"
                         for k in ("z_sinkage", "z_pull", "z_torque"))
        lines.append(f"| {p:g} | {np.mean([r['share'] for r in sel]):.2f} | "
                     f"{sum(r['steady'] for r in sel)} of {len(sel)} | {ms('d_sinkage')} % | "
                     f"{ms('d_pull')} % | {ms('d_torque')} % | {big} |")
    if skipped:
        lines += ["", "Skipped: " + "; ".join(skipped) + "."]
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
