"""A drive from rest under the example's torque ramp: does the slip chatter?

For each transient-slip setting (`diffterra.vehicle.SlipRelaxation`: relaxation length σ,
damping time τ_d) and, with `--baseline PATH`, for another checkout's default drive (e.g. the
model before the transient slip), in a fresh process each: direction changes of the slip,
the speed and the rear sinkage (step-to-step changes below 1e-9 ignored), speed drops while
the torque rises, distance [m] and the slip's range. The example vehicle
(`examples/vehicle.py`) on the paper's 20 % clay, 100 steps of 0.03 s, float64.

    python benchmarks/bench_drive_start.py [--baseline PATH] [--out FILE.md]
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
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp, numpy as np
import diffterra.presets as P
from diffterra import vehicle as V
S, A = P.CLAY_W20, P.paper_angles("clay-w20", 5000.0)
CAR = V.Vehicle(mass=2400.0, wheelbase=3.2, cg_to_front=1.4, cg_height=0.8,
                wheel=P.PAPER_WHEEL, wheel_inertia=2.0)
knots = jnp.array([0.0, 1500.0, 2500.0, 2500.0, 1500.0, 0.0])
settings = json.loads(sys.argv[1])
extra = {}
if settings:
    extra["relaxation"] = V.SlipRelaxation(*settings)
run = jax.jit(lambda k: V.simulate_drive(CAR, S, A, V.torque_profile(k, 100), dt=0.03,
                                         **extra))
final, traj = run(knots)

def flips(y, tol=1e-9):
    d = np.diff(np.asarray(y))
    d = d[np.abs(d) > tol]
    return int(np.sum(np.sign(d[1:]) != np.sign(d[:-1])))

torque = np.asarray(V.torque_profile(knots, 100))
v = np.asarray(traj["v"])
print(json.dumps({"slip": flips(traj["slip"]), "v": flips(v),
                  "z": flips(np.asarray(traj["sinkage"])[:, 1]),
                  "drops": int(np.sum(np.diff(v)[np.diff(torque) > 0] < -1e-12)),
                  "x": float(final.x), "smin": float(np.min(traj["slip"])),
                  "smax": float(np.max(traj["slip"]))}))
'''

SETTINGS = [(0.15, 0.0), (0.15, 0.05), (0.15, 0.1), (0.15, 0.2), (0.1, 0.1), (0.3, 0.1)]


def measure(tree, settings):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["PYTHONPATH"] = tree
    out = subprocess.run([sys.executable, "-c", CASE, json.dumps(settings)], env=env, cwd=tree,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="path of another checkout: its default drive")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "drive_start.md"))
    args = ap.parse_args(argv)
    rows = []
    if args.baseline:
        rows.append(("baseline checkout, its default", measure(args.baseline, None)))
    for sigma, tau in SETTINGS:
        rows.append((f"σ = {sigma} m, τ_d = {tau} s", measure(ROOT, [sigma, tau])))
        print(rows[-1], flush=True)
    import jax

    lines = ["# Drive from rest: slip chatter", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, JAX {jax.__version__}"
             ", float64. Command: `python benchmarks/bench_drive_start.py"
             + (f" --baseline {args.baseline}` (baseline: commit {commit_of(args.baseline)}; "
                f"this tree: {commit_of(ROOT)} + working changes)"
                if args.baseline else "`")
             + ". The example vehicle on the 20 % clay from rest, torque ramp "
             "0 → 1500 → 2500 → 2500 → 1500 → 0 N·m over 3 s (100 steps of 0.03 s); "
             "direction changes of each series (one is expected: the torque falls).", "",
             "| drive | slip changes | speed changes | sinkage changes | speed drops while "
             "torque rises | distance [m] | slip range |", "|---|---:|---:|---:|---:|---:|---|"]
    for label, r in rows:
        lines.append(f"| {label} | {r['slip']} | {r['v']} | {r['z']} | {r['drops']} | "
                     f"{r['x']:.4f} | {r['smin']:.3f} … {r['smax']:.3f} |")
    write_report(lines, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
