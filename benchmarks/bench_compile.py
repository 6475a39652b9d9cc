"""Compile time of the nested solves: trace + lower and XLA compile, each case cold in a fresh
process (no persistent compilation cache), optionally against another checkout as baseline.

Cases (float64, the paper's wheel on the 20 % clay, default quadrature):
- `solve`: one sinkage solve of two loads (`_solve`, as the vehicle helpers inline it);
- `solve grad`: its torque's gradient w.r.t. slip;
- `climb_slip`: the common slip on a slope (`diffterra.vehicle.climb_slip`);
- `max_climb_slope + jacfwd`: the steepest slope and its forward-mode gradient w.r.t. the
  soil (as `examples/vehicle.py` compiles it);
- `drive fwd` / `drive jacfwd`: 100 steps of `simulate_drive` from its default start, forward
  and forward-mode d(distance)/d(six torque knots), no checkpointing.

    python benchmarks/bench_compile.py [--baseline PATH] [--out benchmarks/results/compile.md]

`--baseline PATH`: a checkout of an earlier commit (e.g. `git worktree add /tmp/base COMMIT`);
its rows are measured in the same run, so the ratios compare like with like.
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
import diffterra.presets as P
from diffterra import vehicle as V
from diffterra._sinkage import _solve
from diffterra._quadrature import DEFAULT_QUADRATURE as Q
S, A, W = P.CLAY_W20, P.paper_angles("clay-w20", 5000.0), P.PAPER_WHEEL
CAR = V.Vehicle(mass=2400.0, wheelbase=3.2, cg_to_front=1.4, cg_height=0.8, wheel=W,
                wheel_inertia=2.0)
loads, knots = jnp.array([5000.0, 6000.0]), jnp.array([0.0, 1500, 2500, 2500, 1500, 0])

def drive_x(k):
    return V.simulate_drive(CAR, S, A, V.torque_profile(k, 100), dt=0.03,
                            checkpoint=False)[0].x

def steepest(soil):
    def f(s):
        alpha, slip = V.max_climb_slope(CAR, s, A)
        return alpha, slip
    return jax.jacfwd(f, has_aux=True)(soil)

cases = {
    "solve": (lambda w, s: _solve(W, S, A, w, s, Q, None, 60).torque, (loads, jnp.array(0.1))),
    "solve grad": (jax.grad(lambda w, s: _solve(W, S, A, w, s, Q, None, 60).torque.sum(),
                            argnums=1), (loads, jnp.array(0.1))),
    "climb_slip": (lambda a: V.climb_slip(CAR, S, A, a).slip, (jnp.array(0.1),)),
    "max_climb_slope + jacfwd": (steepest, (S,)),
    "drive fwd": (drive_x, (knots,)),
    "drive jacfwd": (jax.jacfwd(drive_x), (knots,)),
}
fn, args = cases[sys.argv[1]]
t0 = time.perf_counter()
lowered = jax.jit(fn).lower(*args)
t1 = time.perf_counter()
compiled = lowered.compile()
t2 = time.perf_counter()
jax.block_until_ready(compiled(*args))
t3 = time.perf_counter()
jax.block_until_ready(compiled(*args))
t4 = time.perf_counter()
print(json.dumps({"trace": t1 - t0, "compile": t2 - t1, "run": t4 - t3}))
'''

CASES = ("solve", "solve grad", "climb_slip", "max_climb_slope + jacfwd", "drive fwd",
         "drive jacfwd")


def measure(tree: str, case: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("JAX_COMPILATION_CACHE_DIR", "XLA_FLAGS")}
    env["PYTHONPATH"] = tree
    out = subprocess.run([sys.executable, "-c", CASE, case], env=env, cwd=tree,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="path of another checkout, measured in the same run")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "compile.md"))
    args = ap.parse_args(argv)
    trees = [("this tree", ROOT)] + ([("baseline", args.baseline)] if args.baseline else [])
    rows = {}
    for case in CASES:
        for label, tree in trees:
            rows[case, label] = measure(tree, case)
            r = rows[case, label]
            print(f"{case:>26} {label:>10}: trace {r['trace']:.1f} s, compile "
                  f"{r['compile']:.1f} s, run {1e3 * r['run']:.1f} ms", flush=True)
    import jax

    lines = ["# Compile time of the nested solves", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, JAX {jax.__version__}"
             ", float64, each case cold in a fresh process (no persistent cache); one run. "
             "Command: `python benchmarks/bench_compile.py"
             + (f" --baseline {args.baseline}` (baseline: commit {commit_of(args.baseline)}; "
                f"this tree: {commit_of(ROOT)} + working changes)"
                if args.baseline else "`") + ".", ""]
    head = "| case | trace + lower [s] | XLA compile [s] | total [s] | run [ms] |"
    if args.baseline:
        head += " baseline total [s] | baseline / this |"
    lines += [head, "|---|---:|---:|---:|---:|" + ("---:|---:|" if args.baseline else "")]
    for case in CASES:
        r = rows[case, "this tree"]
        total = r["trace"] + r["compile"]
        line = (f"| {case} | {r['trace']:.1f} | {r['compile']:.1f} | {total:.1f} | "
                f"{1e3 * r['run']:.1f} |")
        if args.baseline:
            b = rows[case, "baseline"]
            bt = b["trace"] + b["compile"]
            line += f" {bt:.1f} | {bt / total:.2f}× |"
        lines.append(line)
    lines += ["", "Timing noise on this machine is about ±30 %: repeat before believing a "
              "ratio near 1."]
    if args.baseline:
        lines += ["", "The drive rows compile each tree's own drive step: a baseline before "
                  "the transient slip (2026-12-17) steps eq. 2's slip, a different model."]
    write_report(lines, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
