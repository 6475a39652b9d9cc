"""3D single-wheel runs (`sph.wheel_run(dim=3)`: half of the paper's 570 × 300 mm bin against
the symmetry plane at the wheel's mid-plane) against the paper and the 2D rig: steady verdict
and its parts, sinkage, rut depth on the mid-plane, side-berm height, drawbar pull, torque,
vertical force, contact angles, wall time. Runs load from the cache when they are there.

    python benchmarks/bench_wheel3d.py [--conditions clay-w20:7000:0.4,...|paper|heldout]
        [--travel M] [--spacing M] [--float32] [--cache DIR]
        [--out benchmarks/results/wheel3d.md] [--resume]

Settings without a flag are the 3D wheel test's defaults (`sph.WHEEL_RUN_DEFAULTS[3]`, the
3D grid's: dx 30 mm, 0.222 m/s, 1.5 m, 60 frames with 16 kept, CFL 0.3, each soil's mass
scaling `sph.wheel_mass_scale`, × 8 on the 20 % clay and × 12 on the 15 %), so
`--conditions paper --float32` runs the grid.

Writes the markdown report and, beside it, a CSV of the summaries with their provenance
(`wheel3d.csv`: solver version, settings, wall time), small enough to commit.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from _report import commit_of, parse_conditions, write_report  # noqa: E402

from diffterra import sph  # noqa: E402
from diffterra.calibrate import Plan, _summaries  # noqa: E402

#: the paper's 3D FEM–SPH figures for the 20 % clay: the rut at 7000 N / 40 % (section 4, Fig. 9:
#: "approximately 40 mm", soil accumulated nearly symmetrically on both sides) and the angle
#: ranges over its grid (section 5.2: entry 26–33°; maximum stress 10–18°, the range the 3D
#: issue states)
PAPER = {"rut_mm": "~40 (7000 N, slip 0.4)", "theta_f": "26–33", "theta_m": "10–18"}
#: the 2D rig's figures for the same conditions (benchmarks/results/steady.md, solver
#: 2026-12-14a, default settings: dx 20 mm, 0.8 m of travel)
PLANE_STRAIN = {("clay-w20", 7000.0, 0.4): {"sinkage_mm": 105.5, "pull_N": -756.0,
                                             "theta_f": 60.3, "theta_m": 27.3}}

COLUMNS = _summaries.COLUMNS
WHEEL_BIN_BREADTH, WHEEL_BIN_DEPTH = sph._scenes.WHEEL_BIN_BREADTH, sph._scenes.WHEEL_BIN_DEPTH
#: the settings a run takes where no flag is given: the 3D wheel test's defaults (the grid's)
D3 = sph.WHEEL_RUN_DEFAULTS[3]


def entry_geometry(sinkage, theta_f_deg, radius=sph._scenes.WHEEL_RADIUS):
    """(θ0 [deg], rise [m]): θ0 = arccos(1 − z/r), the entry angle of a rim sunk by z [m] into
    an undisturbed surface, and r(1 − cos θf) − z, the height above that surface at which
    the soil first touches the rim at the entry angle θf [deg] (eq. 5's geometry)."""
    theta0 = math.degrees(math.acos(min(max(1.0 - sinkage / radius, -1.0), 1.0)))
    return theta0, radius * (1.0 - math.cos(math.radians(theta_f_deg))) - sinkage

#: `--conditions paper`: the paper's 16 conditions (section 3: slips 0.1–0.4 × 5000 / 7000 N ×
#: the 15 % and 20 % clays), the 20 % clay at 7000 N first (the paper's rut and angle figures)
PAPER_GRID = ",".join(f"{soil}:{load}:{slip}" for soil in ("clay-w20", "clay-w15")
                      for load in (7000, 5000) for slip in (0.4, 0.3, 0.2, 0.1))
#: `--conditions heldout`: the calibration's held-out conditions (`diffterra.calibrate.Plan`,
#: the paper's validation case 6000 N / 0.08 and slips between the grid's) for both clays
HELDOUT_GRID = ",".join(f"{soil}:{load:g}:{slip:g}" for soil in ("clay-w20", "clay-w15")
                        for load, slip in Plan.heldout)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default="clay-w20:7000:0.4",
                    help="soil:load:slip triples, comma separated (load [N]), 'paper' for "
                         "the paper's 16 conditions or 'heldout' for the calibration's "
                         "held-out ones")
    ap.add_argument("--travel", type=float, default=None,
                    help=f"travel at speed [m] (default {D3.travel:g}, rerun longer until "
                         "steady: --max-travel)")
    ap.add_argument("--max-travel", type=float, default=None,
                    help="a run not steady after its travel is rerun with "
                         f"{sph.WHEEL_TRAVEL_STEP:g} m more up to this [m] (default: "
                         f"{D3.max_travel:g} without --travel, else --travel)")
    ap.add_argument("--spacing", type=float, default=D3.spacing,
                    help=f"particle spacing dx [m] (default {D3.spacing:g})")
    ap.add_argument("--float32", action="store_true", help="run in float32")
    ap.add_argument("--speed", type=float, default=D3.speed,
                    help=f"forward speed [m/s] (default {D3.speed:g}: the paper's test, "
                         "0.8 km/h)")
    ap.add_argument("--breadth", type=float, default=None,
                    help="bin breadth across [m] (default the paper's 0.57; half simulated)")
    ap.add_argument("--depth", type=float, default=None,
                    help="soil depth [m] (default the paper's 0.3)")
    ap.add_argument("--side-walls", choices=[w.value for w in sph.SideWalls],
                    default=sph.SideWalls.DUMMY.value,
                    help="the bin's side walls: rough dummy particles or free slip")
    ap.add_argument("--flow-stress-ratio", type=float, default=None,
                    help="the 3D cone's Kt instead of the preset's (1: circular cone)")
    ap.add_argument("--mass-scale", type=float, default=None,
                    help="mass scaling: the soil's and wheel's inertia times this, weights "
                         "kept (sph.mass_scaled; √ fewer steps; default each soil's, "
                         "sph.wheel_mass_scale: × 8 on clay-w20, × 12 on clay-w15)")
    ap.add_argument("--h-ratio", type=float, default=1.3,
                    help="kernel smoothing length h / dx (the time step stays h = 1.3 dx's)")
    ap.add_argument("--cfl", type=float, default=D3.cfl,
                    help=f"time-step safety factor: dt = cfl · dx / c (default {D3.cfl:g})")
    ap.add_argument("--ahead", type=float, default=None,
                    help="the bin's soil ahead of the wheel's last position [m] (default "
                         f"{sph.WHEEL_BIN_AHEAD_RADII[3]:g} radii: sph.wheel_bin_length)")
    ap.add_argument("--frames", type=int, default=D3.frames,
                    help=f"output frames of a run (default {D3.frames})")
    ap.add_argument("--snapshots", type=int, default=D3.snapshots,
                    help="particle states kept of the last frames (angles, rut, heap growth; "
                         f"default {D3.snapshots})")
    ap.add_argument("--cache", default=sph.default_cache_dir(), help="run cache directory")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "wheel3d.md"))
    ap.add_argument("--resume", action="store_true",
                    help="keep the rows of the CSV beside --out that have these settings and "
                         "this solver version, and run only the other conditions (a grid "
                         "goes on from its committed summaries on a fresh machine)")
    ap.add_argument("--max-runs", type=int, default=None,
                    help="run at most this many conditions (with --resume: a chain of calls "
                         "goes on one run at a time, each with the current code)")
    args = ap.parse_args(argv)
    args.given_travel, args.given_max_travel = args.travel, args.max_travel
    # the travels as the run takes them (a given travel is kept unless --max-travel is given)
    travel = sph.wheel_run_settings(3, travel=args.travel, max_travel=args.max_travel)
    args.travel, args.max_travel = travel["travel"], travel["max_travel"]
    conditions = parse_conditions({"paper": PAPER_GRID, "heldout": HELDOUT_GRID}.get(
        args.conditions, args.conditions))
    args.soils = list(dict.fromkeys(soil for soil, _, _ in conditions))   # in their order
    done = _resumable(args, conditions) if args.resume else {}
    rows, ran, shorter = [], 0, {}
    for i, (soil, load, slip) in enumerate(conditions):
        material = sph.SPH_SOILS[soil]
        if args.flow_stress_ratio is not None:   # a custom soil (its own cache key)
            material = material.replace(flow_stress_ratio=args.flow_stress_ratio)
        key = (_summaries.soil_label(soil, material.flow_stress_ratio), load, slip)
        if key in done:
            rows.append(done[key])
            if float(done[key].get("shorter_particle_steps") or 0) > 0:
                shorter[key] = None   # tried in an earlier call: the CSV keeps their cost only
            print(f"[{i + 1}/{len(conditions)}] {key}: kept from the CSV", flush=True)
            continue
        if args.max_runs is not None and ran >= args.max_runs:
            print(f"[{i + 1}/{len(conditions)}] {key}: left for a later call (--max-runs)",
                  flush=True)
            continue
        ran += 1
        run = sph.wheel_run(soil if args.flow_stress_ratio is None else material, load=load,
                            slip=slip, spacing=args.spacing, speed=args.speed,
                            breadth=args.breadth, depth=args.depth,
                            side_walls=sph.SideWalls(args.side_walls),
                            travel=args.given_travel, max_travel=args.given_max_travel,
                            float32=args.float32, dim=3,
                            frames=args.frames, snapshots=args.snapshots,
                            cache_dir=args.cache, progress=True, mass_scale=args.mass_scale,
                            h_ratio=args.h_ratio, ahead=args.ahead, cfl=args.cfl)
        row = _summaries.summary_row(run, soil)
        shorter[key] = run.summary.get("shorter_travels", [])
        settings = _settings(args, soil)
        row.update(soil=key[0], breadth_m=settings["breadth_m"],
                   depth_m=settings["depth_m"])   # as asked (the run's depth is snapped)
        rows.append(row)
        print(f"[{i + 1}/{len(conditions)}]", {k: row[k] for k in (
            "soil", "load_N", "slip", "steady", "sinkage_m", "rut_depth_m", "drawbar_pull_N",
            "wall_s")}, flush=True)
        _write(args, rows, shorter)   # after every run: a grid stopped part way keeps it
    _write(args, rows, shorter)       # the report also when every row came from the CSV


def _mass_scale(args, soil: str) -> float:
    """The mass scaling of `soil`'s runs: --mass-scale, else the soil's own (as the run
    takes it: `sph.wheel_run_settings`)."""
    return sph.wheel_run_settings(3, sph.SPH_SOILS[soil], mass_scale=args.mass_scale)[
        "mass_scale"]


def _settings(args, soil: str) -> dict:
    """The CSV columns that say how a row of `soil` (a preset's name) was run (a resumed row
    must match them)."""
    return dict(spacing_m=args.spacing, speed_m_s=args.speed,
                breadth_m=WHEEL_BIN_BREADTH if args.breadth is None else args.breadth,
                depth_m=WHEEL_BIN_DEPTH[3] if args.depth is None else args.depth,
                side_walls=args.side_walls,
                travels=sph.wheel_travels(args.travel, args.max_travel, args.frames),
                float32=args.float32, solver_version=sph.SOLVER_VERSION,
                snapshots=args.snapshots, mass_scale=_mass_scale(args, soil),
                h_ratio=args.h_ratio, cfl=args.cfl,
                bin_ahead_m=(sph.WHEEL_BIN_AHEAD_RADII[3] * sph._scenes.WHEEL_RADIUS
                             if args.ahead is None else args.ahead))


def _throughput(row) -> float:
    """A run's particle-steps per second of its own wall time: (soil + wall particles) ×
    steps / wall_s (the speed targets' measure)."""
    return (row["particles"] + row["wall_particles"]) * row["steps"] / row["wall_s"]


def _resumable(args, conditions) -> dict:
    """{(soil label, load, slip): row} of the CSV beside `args.out` run with these settings
    (each soil of `conditions` with its own)."""
    path = os.path.splitext(args.out)[0] + ".csv"
    if not os.path.exists(path):
        return {}
    rows, out = _summaries.read_summaries(path), {}
    ratio = args.flow_stress_ratio
    for name in {soil for soil, _, _ in conditions}:   # the row a run would return (`matching`)
        label = _summaries.soil_label(
            name, sph.SPH_SOILS[name].flow_stress_ratio if ratio is None else ratio)
        for (load, slip), row in _summaries.matching(
                [r for r in rows if r["soil"] == label], _settings(args, name)).items():
            out[(label, load, slip)] = row
    return out


def _write(args, rows, shorter=None):
    """The CSV of `rows` and the markdown report, at `args.out`; `shorter`: {row key: the
    shorter runs tried before it} (`WheelRun.summary["shorter_travels"]`)."""
    csv_path = os.path.splitext(args.out)[0] + ".csv"
    os.makedirs(os.path.dirname(os.path.abspath(csv_path)), exist_ok=True)
    _summaries.write_summaries(csv_path, rows)

    def mm(v):
        return "—" if not math.isfinite(v) else f"{1e3 * v:.1f}"

    def pm(text, se, scale=1.0, digits=0):
        """`text` ± the standard error `se` (a row written before the column: `text`)."""
        ok = isinstance(se, (int, float)) and math.isfinite(se)
        return f"{text} ± {scale * se:.{digits}f}" if ok else text

    cmd = (f"python benchmarks/bench_wheel3d.py --conditions {args.conditions}"
           + (f" --travel {args.given_travel:g}" if args.given_travel is not None else "")
           + (f" --max-travel {args.given_max_travel:g}"
              if args.given_max_travel is not None else "")
           + (f" --spacing {args.spacing:g}" if args.spacing != D3.spacing else "")
           + (" --float32" if args.float32 else "")
           + (f" --flow-stress-ratio {args.flow_stress_ratio:g}"
              if args.flow_stress_ratio is not None else "")
           + (f" --speed {args.speed:g}" if args.speed != D3.speed else "")
           + (f" --breadth {args.breadth:g}" if args.breadth is not None else "")
           + (f" --depth {args.depth:g}" if args.depth is not None else "")
           + (f" --side-walls {args.side_walls}" if args.side_walls != "dummy" else "")
           + (f" --frames {args.frames}" if args.frames != D3.frames else "")
           + (f" --snapshots {args.snapshots}" if args.snapshots != D3.snapshots else "")
           + (f" --mass-scale {args.mass_scale:g}" if args.mass_scale is not None else "")
           + (f" --h-ratio {args.h_ratio:g}" if args.h_ratio != 1.3 else "")
           + (f" --ahead {args.ahead:g}" if args.ahead is not None else "")
           + (f" --cfl {args.cfl:g}" if args.cfl != D3.cfl else "")
           + f" --out {args.out}")
    breadth_mm = round(1e3 * (WHEEL_BIN_BREADTH if args.breadth is None else args.breadth))
    simulated_mm = round(1e3 * sph.wheel_bin_breadth(
        WHEEL_BIN_BREADTH if args.breadth is None else args.breadth, args.spacing), 1)
    depth_mm = round(1e3 * (WHEEL_BIN_DEPTH[3] if args.depth is None else args.depth))
    lines = ["# 3D single-wheel runs against the paper and the 2D rig", "",
             f"Generated by `{cmd}` (commit {commit_of(os.path.dirname(HERE))}, solver "
             f"{sph.SOLVER_VERSION}) on {platform.machine()}, {os.cpu_count()} CPU cores, JAX "
             f"{jax.__version__}, {time.strftime('%Y-%m-%d')}; wall times are those of the "
             "runs themselves (also when loaded from the cache). Scene: rigid wheel r = "
             "0.4154 m, b = 0.285 m (flat sides: a sharp tread edge), friction 0.4, "
             + ("the paper's bin section 570 mm" if args.breadth is None
                else f"a bin section {breadth_mm} mm (the paper's: 570 mm)")
             + (f" ({simulated_mm:g} mm simulated: the half rounded to whole rows of dx, "
                "`sph.wheel_bin_breadth`)" if simulated_mm != breadth_mm else "")
             + f" × {depth_mm} mm"
             + ("" if args.depth is None else " deep (the paper's: 300 mm)")
             + (", free-slip side walls" if args.side_walls == "free-slip"
                else ", side walls of dummy particles (rough)")
             + " simulated as its half against a free-slip "
             f"symmetry plane at the wheel's mid-plane, dx = {args.spacing * 1e3:g} mm, "
             f"{args.travel:g} m of travel"
             + (f" (a run not steady rerun with {sph.WHEEL_TRAVEL_STEP:g} m more, frames in "
                f"proportion, up to {args.max_travel:g} m: `sph.wheel_travels`; each run's "
                "travel in the table)" if args.max_travel > args.travel else "")
             + f" at {args.speed:g} m/s after 0.15 s of settling and a 0.15 s ω "
             "ramp, " + ("float32" if args.float32 else "float64")
             + (", each soil mass scaled to a P-wave speed of "
                f"{D3.wave_speed:g} m/s (`sph.wheel_mass_scale`: × "
                + " and × ".join(f"{_mass_scale(args, s):g} on {s}" for s in args.soils)
                + "; inertia of soil and wheel, weights kept: `sph.mass_scaled`)"
                if args.mass_scale is None else
                f", mass scaled × {args.mass_scale:g} (inertia of soil and wheel; weights "
                "kept: `sph.mass_scaled`)" if args.mass_scale != 1.0 else "")
             + (f", h = {args.h_ratio:g} dx (the time step of h = 1.3 dx)"
                if args.h_ratio != 1.3 else "")
             + (f", {1e3 * args.ahead:g} mm of soil ahead of the wheel's last position (the "
                f"default: {sph.WHEEL_BIN_AHEAD_RADII[3]:g} radii)"
                if args.ahead is not None else "")
             + (f", CFL {args.cfl:g} (default {D3.cfl:g})" if args.cfl != D3.cfl else "")
             + ". Summaries in "
             f"`{os.path.basename(csv_path)}`. Steady: the paper's sinkage rule (`sph."
             "steady_window`, smoothed over "
             f"{1e3 * sph._results.STEADY_SMOOTH_TRAVEL[3]:g} mm of travel, windows of at "
             f"least {1e3 * sph._results.STEADY_MIN_TRAVEL[3]:g} mm: "
             "benchmarks/results/wheel3d_travel.md), the frame-mean drawbar pull's trend "
             "over the averaging window "
             f"(from the steady window's start) within {100 * sph.PULL_TREND_LIMIT:g} % of W "
             "per metre, and the heap ahead over the last snapshots gathering at most "
             f"{100 * sph.HEAP_GROWTH_LIMIT:g} % of the swept section per metre. Forces are "
             "means over the steady window of each frame's mean (solver "
             "2026-12-18a on; earlier reports sampled each frame's last step); ± the steady "
             "means' standard errors (`WheelRun.uncertainty`: the frames' scatter with its "
             "serial correlation; angles over the snapshots).", "",
             "| condition | travel [m] | steady (sinkage rule / pull trend ± its standard "
             "error [% W/m] / heap growth ± its standard error [%/m]) | "
             "sinkage [mm] | rut (mid-plane) [mm] | berm [mm] | pull [N] | torque [N·m] | "
             "Fz / W | θf / θm / θr [°] | particles (walls) | wall [s] | particle-steps/s |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['soil']} {r['load_N']:g} N / {r['slip']:g} | {r['travel_m']:g} | "
            f"{'yes' if r['steady'] else 'no'} ({'yes' if r['steady_sinkage'] else 'no'} / "
            f"{100 * r['pull_trend_W_per_m']:+.1f} ± {100 * r['pull_trend_se_W_per_m']:.1f} / "
            f"{100 * r['heap_growth_ratio']:+.1f} ± "
            f"{100 * r.get('heap_growth_se', math.nan):.1f}) | "
            f"{pm(mm(r['sinkage_m']), r.get('sinkage_se_m'), 1e3, 1)} | "
            f"{mm(r['rut_depth_m'])} | {mm(r['berm_height_m'])} | "
            f"{pm(format(r['drawbar_pull_N'], '.0f'), r.get('drawbar_pull_se_N'))} | "
            f"{pm(format(r['torque_Nm'], '.0f'), r.get('torque_se_Nm'))} | "
            f"{r['vertical_force_N'] / r['load_N']:.3f} | "
            + " / ".join(pm(format(r[f'theta_{a}_deg'], '.1f'), r.get(f'theta_{a}_se_deg'),
                            digits=1) for a in "fmr")
            + f" | {r['particles']} "
            f"({r['wall_particles']}) | {r['wall_s']:.0f} | {_throughput(r):.2g} |")
    tried = [(key, d) for key, ds in (shorter or {}).items() for d in ds or ()]
    earlier = [key for key, ds in (shorter or {}).items() if ds is None]
    if tried:
        lines += ["", "Runs not steady at a shorter travel, each rerun longer (the row above is "
                  "the rerun; these runs stay in the cache):", "",
                  "| condition | travel [m] | steady (sinkage rule / pull trend [% W/m] / heap "
                  "growth [%/m]) | sinkage [mm] | pull [N] | torque [N·m] | wall [s] |",
                  "|---|---:|---|---:|---:|---:|---:|"]
        for (soil, load, slip), d in tried:
            lines.append(
                f"| {soil} {load:g} N / {slip:g} | {d['travel_m']:g} | "
                f"{'yes' if d['steady'] else 'no'} ({'yes' if d['steady_sinkage'] else 'no'} "
                f"/ {100 * d['pull_trend_W_per_m']:+.1f} / {100 * d['heap_growth_ratio']:+.1f})"
                f" | {mm(d['sinkage_m'])} | {d['drawbar_pull_N']:.0f} | {d['torque_Nm']:.0f} | "
                f"{d['wall_s']:.0f} |")
    if earlier:
        by_key = {(r["soil"], r["load_N"], r["slip"]): r for r in rows}
        lines += ["", "Rows rerun longer in an earlier call (`--resume`; the CSV keeps only the "
                  "cost of their shorter runs, whose runs stay in that machine's cache): "
                  + "; ".join(f"{soil} {load:g} N / {slip:g} "
                              f"({float(by_key[(soil, load, slip)]['shorter_particle_steps']):.3g}"
                              f" particle-steps, "
                              f"{float(by_key[(soil, load, slip)]['shorter_wall_s']):.0f} s)"
                              for soil, load, slip in earlier) + "."]
    lines += ["", "Against the paper (3D FEM–SPH; a rigid wheel of the tire's outer contour, "
              "hard normal contact, friction 0.4, SPH particles of ~18 mm) and the 2D rig "
              "(plane strain, `benchmarks/results/steady.md`, 0.8 m of travel). The paper gives "
              f"ranges over its 20 % clay grid (θf {PAPER['theta_f']}°, θm {PAPER['theta_m']}°, "
              "section 5.2) and one rut depth (20 % clay, 7000 N / 0.4: "
              f"{PAPER['rut_mm'].split(' (')[0]} mm). The entry geometry splits θf in two: "
              "θ0 = arccos(1 − z/r), where a rim sunk by z meets the undisturbed surface, and the "
              "height r(1 − cos θf) − z above that surface at which the soil, pushed up the "
              "wheel's front, first touches the rim.", "",
              "| condition | θf (direct / image) [°] | θ0 = arccos(1 − z/r) [°] | front contact "
              "above the surface [mm] | θm (direct / image) [°] | paper θf / θm [°] | rut [mm] "
              "(paper) | 2D rig: sinkage [mm] / pull [N] / θf / θm [°] |",
              "|---|---|---:|---:|---|---|---|---|"]
    for r in rows:
        soil = r["soil"].split(" (")[0]
        two = PLANE_STRAIN.get((soil, r["load_N"], r["slip"]))
        theta0, rise = entry_geometry(r["sinkage_m"], r["theta_f_deg"])
        paper_rut = (f" ({PAPER['rut_mm'].split(' (')[0]})"
                     if (soil, r["load_N"], r["slip"]) == ("clay-w20", 7000.0, 0.4) else "")
        lines.append(
            f"| {r['soil']} {r['load_N']:g} N / {r['slip']:g} | {r['theta_f_deg']:.1f} / "
            f"{r.get('image_theta_f_deg', math.nan):.1f} | {theta0:.1f} | {mm(rise)} | "
            f"{r['theta_m_deg']:.1f} / {r.get('image_theta_m_deg', math.nan):.1f} | "
            + (f"{PAPER['theta_f']} / {PAPER['theta_m']}" if soil == "clay-w20" else "—")
            + f" | {mm(r['rut_depth_m'])}{paper_rut} | "
            + (f"{two['sinkage_mm']} / {two['pull_N']:.0f} / {two['theta_f']} / "
               f"{two['theta_m']}" if two else "—") + " |")
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
