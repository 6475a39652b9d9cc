"""Virtual test rig on the command line.

    python -m diffterra.sph wheel --soil clay-w20 --load 5000 --slip 0.2 [--dim 3|2]
                                  [--spacing M] [--out DIR] [--json]
        (3D unless --dim 2; spacing, speed, travel, frames, CFL and mass scaling default to the
        dimension's `sph.WHEEL_RUN_DEFAULTS`: --float32 is a run of the 3D grid,
        benchmarks/results/wheel3d_grid.md)
    python -m diffterra.sph plate --soil clay-w20 [--plate-width M] [--max-sinkage M]
                                  [--out DIR] [--json]
    python -m diffterra.sph column [--spacing M] [--out DIR] [--json]

SI units: m, N, N·m, Pa, s; angles in degrees. float64 unless --float32.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

import jax


def _soil_names():
    from ._material import SPH_SOILS

    return sorted(SPH_SOILS)


def _side_wall_names():
    from ._scenes import SideWalls

    return [w.value for w in SideWalls]


def _parser():
    from ._scenes import WHEEL_RADIUS, WHEEL_RUN_DEFAULTS, WHEEL_TRAVEL_STEP, WHEEL_WIDTH

    ap = argparse.ArgumentParser(prog="python -m diffterra.sph",
                                 description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="scene", required=True)

    def common(p, spacing, frames=40):
        p.add_argument("--soil", default="clay-w20", choices=_soil_names(),
                       help="soil preset (paper Table 2/3 clays, or the collapse sand)")
        p.add_argument("--spacing", type=float, default=spacing,
                       help="particle spacing dx [m]" + (f" (default {spacing})" if spacing
                                                         else defaults("spacing")))
        p.add_argument("--out", help="directory for time series (CSV), profiles, snapshots")
        p.add_argument("--json", action="store_true", help="print only a JSON summary")
        p.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
        p.add_argument("--frames", type=int, default=frames,
                       help="output frames" + (f" (default {frames})" if frames
                                               else defaults("frames")))
        p.add_argument("--quiet", action="store_true", help="no progress bar")

    def defaults(name):
        return (" (default: " + ", ".join(f"{getattr(d, name):g} in {dim}D"
                                          for dim, d in WHEEL_RUN_DEFAULTS.items()) + ")")

    w = sub.add_parser("wheel", help="single-wheel test: sinkage, traction, torque, angles")
    common(w, None, None)
    w.add_argument("--load", type=float, default=5000.0, help="vertical load W [N]")
    w.add_argument("--slip", type=float, default=0.2, help="slip ratio s (eq. 2) [-]")
    w.add_argument("--radius", type=float, default=WHEEL_RADIUS,
                   help="wheel radius [m] (paper tire)")
    w.add_argument("--width", type=float, default=WHEEL_WIDTH, help="wheel width [m] (paper tire)")
    w.add_argument("--speed", type=float, default=None,
                   help="steady forward speed [m/s]" + defaults("speed"))
    w.add_argument("--travel", type=float, default=None,
                   help="travel at speed [m]" + defaults("travel"))
    w.add_argument("--max-travel", type=float, default=None,
                   help="travel until steady: a run not steady after its travel is rerun "
                        f"with {WHEEL_TRAVEL_STEP:g} m more (frames in proportion) up to this "
                        "[m]; with --travel, that travel; without it" + defaults("max_travel"))
    w.add_argument("--dim", type=int, choices=(2, 3), default=3,
                   help="3 (default): half the paper's bin against a symmetry plane at the "
                        "wheel's mid-plane (forces of the whole wheel; minutes a run); 2: "
                        "plane strain (seconds to a minute; its wheel bulldozes on the 20 %% "
                        "clay, benchmarks/results/steady.md)")
    w.add_argument("--depth", type=float, default=None,
                   help="soil bin depth [m] (default 0.4 in 2D, the paper's 0.3 in 3D)")
    w.add_argument("--breadth", type=float, default=None,
                   help="3D: soil bin breadth [m] (default the paper's 0.57)")
    w.add_argument("--side-walls", choices=_side_wall_names(), default=None,
                   help="3D: the bin's side walls, rough dummy particles (default) or free "
                        "slip")
    w.add_argument("--mass-scale", type=float, default=None,
                   help="3D: the soil's and the wheel's inertia × this, their weights kept "
                        "(sph.mass_scaled: √ fewer steps; default in 3D the soil's, "
                        "sph.wheel_mass_scale: its P-wave speed slowed to "
                        f"{WHEEL_RUN_DEFAULTS[3].wave_speed:g} m/s, × 8 on clay-w20, × 12 on "
                        "clay-w15)")
    w.add_argument("--cfl", type=float, default=None,
                   help="time-step safety factor [-]" + defaults("cfl"))
    w.add_argument("--cache", metavar="DIR",
                   help="cache finished runs in DIR by their parameters (a re-run loads them)")
    p = sub.add_parser("plate", help="strip plate pushed in at constant rate: p(z)")
    common(p, 0.01)
    p.add_argument("--plate-width", type=float, default=0.1, help="plate width b [m]")
    p.add_argument("--rate", type=float, default=0.05, help="penetration rate [m/s]")
    p.add_argument("--max-sinkage", type=float, default=0.05, help="final sinkage [m]")
    c = sub.add_parser("column", help="granular column collapse (validation)")
    common(c, 0.005)
    c.set_defaults(soil="collapse-sand")
    c.add_argument("--duration", type=float, default=0.6, help="simulated time [s]")
    return ap


def _fail(msg):
    print(f"error: {msg}", file=sys.stderr)
    return 2


def _write_csv(path, header, rows):
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(header)
        wr.writerows(rows)
    os.replace(tmp, path)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .._compilation_cache import enable_compilation_cache

    enable_compilation_cache()
    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from . import _results, _rollout, _runs, _scenes
    from ._material import SPH_SOILS

    dtype = jnp.float32 if args.float32 else jnp.float64
    soil = SPH_SOILS[args.soil]
    if args.spacing is not None and not args.spacing > 0:
        return _fail(f"--spacing must be positive [m], got {args.spacing}")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    try:
        if args.scene == "wheel":
            run = _runs.wheel_run(args.soil, load=args.load, slip=args.slip,
                                  spacing=args.spacing, speed=args.speed, travel=args.travel,
                                  depth=args.depth, cfl=args.cfl, radius=args.radius,
                                  width=args.width, frames=args.frames,
                                  float32=args.float32, cache_dir=args.cache,
                                  progress=not (args.quiet or args.json), dim=args.dim,
                                  breadth=args.breadth, side_walls=args.side_walls,
                                  mass_scale=args.mass_scale, max_travel=args.max_travel)
            out = dict(run.summary)
            out.update(wall_s=time.perf_counter() - t0, spacing_m=run.spacing,
                       soil=args.soil, load_N=args.load, slip=args.slip, dim=args.dim,
                       cached=run.cached)
            if args.out:
                _write_wheel_outputs(args.out, run)
        elif args.scene == "plate":
            curve = _runs.plate_run(args.soil, plate_width=args.plate_width, rate=args.rate,
                                    max_sinkage=args.max_sinkage, spacing=args.spacing,
                                    frames=args.frames, float32=args.float32,
                                    progress=not (args.quiet or args.json))
            out = dict(curve.summary)
            out.update(wall_s=time.perf_counter() - t0, soil=args.soil)
            if args.out:
                _write_csv(os.path.join(args.out, "plate.csv"), ["sinkage_m", "pressure_Pa"],
                           zip(curve.sinkage, curve.pressure))
        else:
            scene = _scenes.column_collapse(soil, spacing=args.spacing, dtype=dtype)
            state, series = _rollout.run(scene, args.duration, frames=args.frames,
                                        progress=not (args.quiet or args.json))
            out = _results.column_result(scene, state)
            profile = out.pop("profile_x_m"), out.pop("profile_h_m")
            out.update(particles=scene.cfg.n_soil, steps=int(state.steps),
                       wall_s=time.perf_counter() - t0, soil=args.soil)
            if args.out:
                x = np.asarray(state.x[: scene.cfg.n_soil])
                _write_csv(os.path.join(args.out, "final_positions.csv"), ["x_m", "z_m"], x)
                _write_csv(os.path.join(args.out, "surface.csv"), ["x_m", "height_m"],
                           zip(*profile))
    except (_rollout.SPHError, ValueError) as err:   # ValueError: bad --load, --slip, …
        return _fail(str(err))
    def finite(v):   # JSON has no NaN: null (also inside the shorter runs' records)
        if isinstance(v, dict):
            return {k: finite(x) for k, x in v.items()}
        if isinstance(v, list):
            return [finite(x) for x in v]
        return None if isinstance(v, float) and not math.isfinite(v) else v

    out = finite(out)
    if args.out:
        with open(os.path.join(args.out, "result.json"), "w") as f:
            json.dump(out, f, indent=2)
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:>18}: {v:.6g}" if isinstance(v, float) else f"{k:>18}: {v}")
    return 0


def _write_wheel_outputs(out_dir, run):
    import numpy as np

    from .. import vision

    ws = run.series
    _write_csv(os.path.join(out_dir, "timeseries.csv"),
               ["t_s", "x_m", "sinkage_m", "drawbar_pull_N", "vertical_force_N", "torque_Nm",
                "omega_rad_s"],
               zip(ws["t"], ws["x"], ws["sinkage"], ws["drawbar_pull"], ws["vertical_force"],
                   ws["torque"], ws["omega"]))
    p = run.profile()
    _write_csv(os.path.join(out_dir, "rim_profile.csv"),
               ["theta_deg", "sigma_n_Pa", "tau_Pa", "samples"],
               zip(p.theta_deg, p.sigma_n, p.tau, p.count))
    if run.dim == 3:
        rut = run.rut()
        _write_csv(os.path.join(out_dir, "rut_cross_section.csv"),
                   ["y_m", "surface_height_m"], zip(rut["y_m"], rut["height_m"]))
    snap = os.path.join(out_dir, "snapshots")
    os.makedirs(snap, exist_ok=True)
    n = len(run.snapshots)
    for k in range(max(0, n - 3), n):
        s, name = run.snapshots[k], f"frame_{k - max(0, n - 3):02d}"
        vision.save_png(os.path.join(snap, name + ".png"), run.image(k))
        np.savez_compressed(os.path.join(snap, name + ".npz"), positions=s["positions"],
                            stress=s["stress"], contact_force=s["contact_force"],
                            wheel_centre=s["wheel_centre"], wheel_radius=run.radius,
                            spacing=run.spacing, t=s["t"])


if __name__ == "__main__":
    sys.exit(main())
