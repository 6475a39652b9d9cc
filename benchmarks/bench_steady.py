"""How steady the default single-wheel runs end: the paper's 16 conditions (issue 3).

For each condition (clay-w15 / clay-w20, 5000 / 7000 N, slip 0.1–0.4) with the calibration's
wheel settings (`diffterra.calibrate.Plan`: dx 20 mm, 0.8 m travel at 0.5 m/s, 80 frames over
settling, ramp and travel = 11.9 mm of travel per frame; so the runs are the calibration's own,
shared through the cache): the steady flag of the run (`diffterra.sph.steady_window`:
Savitzky–Golay smoothed sinkage changing by less than 2 % of the travel between frames,
0.24 mm per frame here), where the steady window opens (travel from the start of the drive),
the mean sinkage change per frame over the last 16 frames (0.19 m of travel; negative: the
wheel rises), the largest |change| between two of those frames and the range (max − min) of
the smoothed sinkage over them (the steady rule's smoother; in brackets, of their mean: how
far a run that is not steady wanders around the mean it reports); in the last frame, the rut
left 1–3 wheel radii behind the centre and the bow wave within 2 radii ahead, against the
undisturbed surface (`WheelRun.rut`, `sph.rut_and_bow_wave`; the rut only over soil driven over
from the end of the ω ramp on); over the kept snapshots (the last 32 frames, 0.37 m), the
heap's area ahead (soil above the undisturbed level within 3 radii, cm² per unit width), its
growth per metre of travel (least squares; m²/m, printed in mm: the soil layer gathered per
metre, which in plane strain at constant volume should match the rut depth) and the drawbar
pull's trend over the same frames (% of the load W per metre of travel). Runs load from the
cache (`--cache`, default `diffterra.sph.default_cache_dir()`); missing ones run (~1.5–2 min
each on 2 cores) unless `--cached-only`.

    python benchmarks/bench_steady.py [--cache DIR] [--cached-only] [--soils A,B]
                                      [--ramp S] [--travel M] [--out ...steady.md]

Default soils: the paper's two simulated clays and `clay-w20-cap` (the 20 % clay with an
assumed compaction cap, the calibration what-if); then the 20 % clay's 8 over 1.6 m.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _report import (  # noqa: E402
    bulldozing,
    plan_settings,
    smoothed_range,
    wheel_run_cached,
    write_report,
)

from diffterra import sph  # noqa: E402
from diffterra.calibrate import Plan  # noqa: E402
from diffterra.sph._scenes import WHEEL_RAMP_S, WHEEL_SETTLE_S  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
SLOPE = sph.steady_window.__kwdefaults__["slope"]
T_DRIVE = WHEEL_SETTLE_S + WHEEL_RAMP_S
_PLAN = Plan()
DEFAULTS = _PLAN.wheel_settings()
LAST = 16                               # frames of the trend columns: 0.19 m of travel


# the 20 % clay's eight conditions over 1.6 m (do the slow transient and the heap settle?)
LONG = tuple((load, slip) for load in (5000.0, 7000.0) for slip in (0.1, 0.2, 0.3, 0.4))


def cached(soil, load, slip, cache, settings=DEFAULTS):
    return wheel_run_cached(soil, load, slip, cache, settings)


def row(soil, load, slip, settings, args):
    """One table row: steady verdict, window, sinkage trend, rut and bow wave."""
    if args.cached_only and not cached(soil, load, slip, args.cache, settings):
        return f"| {soil} | {load:.0f} | {slip:g} | not cached |" + " |" * 12
    run = sph.wheel_run(soil, load=load, slip=slip, cache_dir=args.cache, progress=True,
                        **settings)
    z = 1e3 * np.asarray(run.series["sinkage"])
    dz = np.diff(z[-(LAST + 1):])
    band = smoothed_range(run, LAST)
    x = np.asarray(run.series["x"])
    t = np.asarray(run.series["t"])
    rut = run.rut()
    heap = bulldozing(run)
    t_drive = WHEEL_SETTLE_S + (settings.get("ramp") or WHEEL_RAMP_S)
    opens = np.interp(run.summary["steady_from_s"], t, x) - np.interp(t_drive, t, x)
    return (f"| {soil} | {load:.0f} | {slip:g} | {run.summary['steady']} | {opens:.2f} | "
            f"{1e3 * run.summary['sinkage_m']:.1f} | {dz.mean():+.2f} | "
            f"{np.abs(dz).max():.2f} | {band:.1f} ({100 * band / abs(z[-LAST:].mean()):.0f} %) | "
            f"{1e3 * rut['rut_depth_m']:.1f} | "
            f"{1e3 * rut['bow_wave_m']:.1f} | {1e4 * heap['heap_m2']:.0f} | "
            f"{1e3 * heap['heap_growth_m']:+.1f} | {run.summary['drawbar_pull_N']:.0f} | "
            f"{100 * heap['pull_trend_N_per_m'] / load:+.1f} | "
            f"{run.summary['theta_f_deg']:.1f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=sph.default_cache_dir())
    ap.add_argument("--cached-only", action="store_true", help="skip conditions not cached")
    ap.add_argument("--soils", default="clay-w15,clay-w20,clay-w20-cap",
                    help="comma-separated SPH soil presets (e.g. clay-w20-cap)")
    ap.add_argument("--ramp", type=float, default=None,
                    help="ω ramp [s] of the main table's runs (default the scene's 0.15 s)")
    ap.add_argument("--travel", type=float, default=None,
                    help="travel [m] of the main table's runs, frames scaled with it (default "
                         "the calibration's 0.8 m); either option drops the 1.6 m table")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "steady.md"))
    command = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if args.ramp is not None and not args.ramp > 0:
        ap.error(f"--ramp must be positive [s], got {args.ramp}")
    if args.travel is not None and not 0 < args.travel <= 5:
        ap.error(f"--travel must be in (0, 5] m, got {args.travel}")
    settings = plan_settings(args.travel)
    if args.ramp is not None:
        settings["ramp"] = args.ramp
    header = 4
    ramp = settings.get("ramp") or WHEEL_RAMP_S
    per_frame = ((settings["speed"] * (WHEEL_SETTLE_S + ramp) + settings["travel"])
                 / settings["frames"])
    lines = ["# End of the default single-wheel runs: how steady", "",
             f"Generated by `{' '.join(['python benchmarks/bench_steady.py', *command])}` on "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, from "
             "the run cache. Steady rule: smoothed sinkage changing by less than "
             f"{100 * SLOPE:g} % of the travel between frames (`sph.steady_window`). "
             f"Runs: {settings['travel']:g} m of travel, ω ramp {ramp:g} s. "
             f"Trend columns: the last {LAST} of {settings['frames']} frames "
             f"({1e3 * per_frame:.1f} mm of wheel travel per frame).", "",
             "| soil | load [N] | slip | steady | window opens at [m] | sinkage [mm] | "
             "mean Δz per frame [mm] | max \\|Δz\\| [mm] | smoothed range [mm] | "
             "rut behind [mm] | "
             "bow wave ahead [mm] | heap [cm²] | heap growth [mm] | drawbar pull [N] | "
             "pull trend [% W per m] | θf [deg] |",
             "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for soil in args.soils.split(","):
        for load in (5000.0, 7000.0):
            for slip in (0.1, 0.2, 0.3, 0.4):
                lines.append(row(soil, load, slip, settings, args))
    if settings != DEFAULTS:
        write_report(lines, args.out)
        return
    lines += ["", "Longer travel (1.6 m, 160 frames, 10.9 mm per frame; 3.5–5 min per run on two "
              "cores uncached, 2026-12-14):", "", lines[header], lines[header + 1]]
    for load, slip in LONG:
        lines.append(row("clay-w20", load, slip, plan_settings(1.6), args))
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
