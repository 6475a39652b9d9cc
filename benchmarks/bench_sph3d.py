"""Throughput of the 3D SPH step (`Config.dim = 3`): particle-steps per second of a
geostatic bin (full breadth, no body) and of the 3D wheel scene (`wheel_test_3d`: half of the
paper's 570 mm × 300 mm bin against the symmetry plane, the wheel resting on the soil), in
float64 and float32, against the 2D bin of the same spacing; optionally against another
checkout measured in the same run.

    python benchmarks/bench_sph3d.py [--spacing 0.02] [--steps 100] [--baseline PATH]
                                     [--scenes "wheel 3D driven,..."]
                                     [--out benchmarks/results/sph3d.md]

Each case runs in its own process with the tree's `diffterra` on the path (compilation
excluded: one warm-up call, then the best of 2 timed calls of `--steps` steps). The wheel
rows' scene is the 3D wheel test with no travel in the bin of the runs these rows were first
measured for (1.63 m long: start, 2.5 radii ahead; the default is 1.5 radii since): the
same per-step work as a run's, contact included. The driven rows are the 3D grid's run
(7000 N / slip 0.4 at 0.222 m/s, mass scale 4) advanced through a short settling and ω
ramp (0.05 s each), then timed over 4 × `--steps` steps of the drive under each neighbour
schedule (rebuilt every N steps, or `Config.adaptive_rebuild` checked every N): what a
rebuild costs depends on how far the particles move, so these rows are the ones to read
for the schedule. The "wheel 3D grid" rows are the same run in the grid's whole bin (1.5 m
of travel: 19k particles), the scene whose per-particle speed the 3D step's row blocks are
sized for. A baseline checkout without `adaptive_rebuild` skips those rows.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _report import commit_of, write_report  # noqa: E402

CASE = r'''
import json, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from diffterra import sph
kind, dtype, h_ratio, rebuild, spacing, steps = (sys.argv[1], sys.argv[2], float(sys.argv[3]),
                                                 sys.argv[4], float(sys.argv[5]),
                                                 int(sys.argv[6]))
dtype = {"float64": jnp.float64, "float32": jnp.float32}[dtype]
clay = sph.SPH_SOILS["clay-w20"]
if kind == "bin 3D":
    sc = sph.geostatic_bin_3d(clay, length=0.6, breadth=0.285, depth=0.3, spacing=spacing,
                              dtype=dtype, h_ratio=h_ratio)
elif kind == "wheel 3D half":
    sc = sph.wheel_test_3d(clay, load=5000.0, travel=0.0, spacing=spacing, symmetry=True,
                           dtype=dtype, h_ratio=h_ratio, ahead=2.5 * sph._scenes.WHEEL_RADIUS)
elif kind in ("wheel 3D driven", "wheel 3D grid"):   # the grid's run: 7000 N / 0.4,
    # 0.222 m/s, mass scale 4; "grid": its whole 1.5 m bin (19k particles)
    sc = sph.wheel_test_3d(clay, load=7000.0, slip=0.4,
                           travel=1.5 if kind == "wheel 3D grid" else 0.1, speed=0.222,
                           spacing=spacing, symmetry=True, dtype=dtype, h_ratio=h_ratio,
                           mass_scale=4.0, settle=0.05, ramp=0.05,
                           ahead=2.5 * sph._scenes.WHEEL_RADIUS)
else:
    sc = sph.geostatic_bin(clay, width=0.6, depth=0.3, spacing=spacing, dtype=dtype,
                           h_ratio=h_ratio)
import dataclasses
cfg = sc.cfg
if rebuild != "scene":    # "fixed N" or "adaptive N": the neighbour schedule
    how, every = rebuild.split()
    change = {"rebuild_every": int(every)}
    if how == "adaptive" or hasattr(cfg, "adaptive_rebuild"):   # a baseline may lack it
        change["adaptive_rebuild"] = how == "adaptive"
    cfg = dataclasses.replace(cfg, **change)
state = sc.state
if kind != "wheel 3D half" and kind.startswith("wheel"):   # through settling and the ω ramp,
    # then time the drive
    steps *= 4                   # several rebuilds in each timed call, whatever the schedule
    per = cfg.rebuild_every
    steps = -(-steps // per) * per   # `advance` takes whole rebuild intervals
    start = sc.meta["settle"] + sc.meta["ramp"]
    state = sph.advance(state, sc.soil, cfg, per * int(round(start / cfg.dt / per)))
state = sph.advance(state, sc.soil, cfg, steps)
jax.block_until_ready(state.x)
best = float("inf")
for _ in range(2):
    t0 = time.perf_counter()
    out = sph.advance(state, sc.soil, cfg, steps)
    jax.block_until_ready(out.x)
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"n": cfg.n, "n_soil": cfg.n_soil, "capacity": cfg.capacity,
                  "per_step": best / steps, "flags": int(out.flags)}))
'''

#: (scene, dtype, h/dx, neighbour schedule: "scene" (the scene's own), "fixed N" (rebuilt
#: every N steps) or "adaptive N" (checked every N steps, `Config.adaptive_rebuild`))
CASES = (("wheel 3D half", "float32", 1.3, "scene"), ("wheel 3D half", "float64", 1.3, "scene"),
         ("wheel 3D grid", "float32", 1.3, "fixed 20"),
         ("wheel 3D grid", "float32", 1.3, "fixed 13"),   # CFL 0.3's schedule (WHEEL_REBUILD_CFL)
         ("wheel 3D grid", "float32", 1.3, "adaptive 5"),
         ("wheel 3D driven", "float32", 1.3, "fixed 20"),
         ("wheel 3D driven", "float32", 1.3, "adaptive 5"),
         ("wheel 3D driven", "float32", 1.3, "adaptive 10"),
         ("wheel 3D driven", "float32", 1.2, "fixed 20"),
         ("wheel 3D driven", "float32", 1.2, "adaptive 5"),
         ("bin 3D", "float32", 1.3, "scene"), ("bin 3D", "float32", 1.2, "scene"),
         ("bin 3D", "float64", 1.3, "scene"), ("bin 2D", "float64", 1.3, "scene"))


DEFAULT_OUT = os.path.join(HERE, "results", "sph3d.md")


def measure(tree, case, spacing, steps):
    env = dict(os.environ, PYTHONPATH=tree, DIFFTERRA_COMPILATION_CACHE="0")
    out = subprocess.run([sys.executable, "-c", CASE, *map(str, case), str(spacing),
                          str(steps)], capture_output=True, text=True, env=env, cwd=tree)
    if out.returncode:
        raise RuntimeError(f"{case} in {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.02, help="particle spacing [m]")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--baseline", help="path of another checkout, measured in the same run")
    ap.add_argument("--scenes", default=None,
                    help="comma-separated scene kinds to run (default all: "
                         + ", ".join(dict.fromkeys(c[0] for c in CASES)) + ")")
    ap.add_argument("--rounds", type=int, default=1,
                    help="measure every case this many times, in turn (cases interleaved), "
                         "and keep each one's best")
    ap.add_argument("--out", default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    trees = [("this tree", ROOT)] + ([("baseline", args.baseline)] if args.baseline else [])
    rows = {}
    cases = [c for c in CASES if args.scenes is None or c[0] in args.scenes.split(",")]
    for _ in range(args.rounds):
        for case in cases:
            for label, tree in trees:
                if label == "baseline" and case[3].startswith("adaptive"):
                    continue
                r = measure(tree, case, args.spacing, args.steps)
                print(case, label, r, flush=True)
                if (case, label) not in rows or r["per_step"] < rows[case, label]["per_step"]:
                    rows[case, label] = r
    import jax

    cmd = (f"python benchmarks/bench_sph3d.py --spacing {args.spacing} --steps {args.steps}"
           + (f" --baseline {args.baseline}" if args.baseline else "")
           + (f' --scenes "{args.scenes}"' if args.scenes else "")
           + (f" --rounds {args.rounds}" if args.rounds != 1 else "")
           + (f" --out {os.path.relpath(args.out, ROOT)}" if args.out != DEFAULT_OUT else ""))
    lines = ["# 3D SPH step: throughput", "",
             f"Generated by `{cmd}` (this tree: commit {commit_of(ROOT)}"
             + (f"; baseline: commit {commit_of(args.baseline)}" if args.baseline else "")
             + f") on {platform.machine()}, {os.cpu_count()} CPU cores, JAX {jax.__version__} "
             f"on CPU, {__import__('time').strftime('%Y-%m-%d')}. Particle-steps/s count all "
             "particles (soil and walls); the soil column counts the soil only. Best of 2 "
             f"calls of {args.steps} steps (the driven wheel scenes: 4× as many, in whole "
             "rebuild intervals, after settling and the ω ramp) after a warm-up call "
             "(compilation excluded)"
             + (f", best of {args.rounds} rounds (cases in turn)" if args.rounds > 1 else "")
             + ".", ""]
    head = ("| scene | dtype | h/dx | neighbours rebuilt | particles (soil) | neighbour "
            "capacity | ms/step | particle-steps/s | soil particle-steps/s | flags |")
    sep = "|---|---|---:|---|---:|---:|---:|---:|---:|---:|"
    if args.baseline:
        head += " baseline ms/step | speed-up |"
        sep += "---:|---:|"
    lines += [head, sep]
    for case in cases:
        r = rows[case, "this tree"]
        line = (f"| {case[0]} | {case[1]} | {case[2]} | {case[3]} | {r['n']} ({r['n_soil']}) | "
                f"{r['capacity']} | {1e3 * r['per_step']:.1f} | {r['n'] / r['per_step']:.3e} | "
                f"{r['n_soil'] / r['per_step']:.3e} | {r['flags']} |")
        if args.baseline and (case, "baseline") in rows:
            b = rows[case, "baseline"]
            line += f" {1e3 * b['per_step']:.1f} | {b['per_step'] / r['per_step']:.2f} |"
        elif args.baseline:
            line += " – | – |"
        lines.append(line)
    lines += ["", "Issue target for the 3D wheel on this 2-core CPU: ≥ 5e5 particle-steps/s in "
              "float32. The machine's timing noise is about ±30 %: a speed-up is believed "
              "when it repeats. No artificial stress in 3D yet."]
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
