"""Speed against accuracy of the Bekker–Wong sinkage solve, measured in one run.

Rows: diffterra at several quadrature rules (order 12 is `diffterra.FAST_QUADRATURE`, order
32 the default), float64 and float32, batch sizes 1, 1e3, 1e5; the paper's method (sinkage
swept 0.01–0.7 m in 0.002 m steps, the step whose Fz is closest to W taken, here vectorised
in JAX with the default quadrature); a plain SciPy implementation (quad + brentq,
`diffterra/_validation/scipy_reference.py`). Errors are relative, against the SciPy reference at
epsrel = 1e-13 on a fixed random sample of each batch. The Jacobian column is the time of the
full Jacobian of (sinkage, Fx, T) w.r.t. the nine parameters kc, kφ, n, c, φ, K, a0, a1, b0
(forward mode, implicit differentiation) divided by the forward solve, at the same batch.

    python benchmarks/bench_bekker_wong.py [--quick] [--baseline PATH] [--rounds K]
        [--out benchmarks/results/bekker_wong.md]

`--baseline PATH`: a checkout of an earlier commit (`git worktree add /tmp/base COMMIT`); its
diffterra rows run in a subprocess of this script in the same run, and the report gives the
ratio of the times (timing noise here is about ±30 %). `--rounds K`: the diffterra rows of
this tree and of the baseline are measured K times in turn and each row keeps its best times,
so that a slow spell of the machine does not fall on one side only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax.sharding import Mesh, NamedSharding, PartitionSpec  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

from _report import best_time as timeit  # noqa: E402
from _report import commit_of, scipy_reference, write_report  # noqa: E402

import diffterra as dt  # noqa: E402
import diffterra.presets as P  # noqa: E402
from diffterra._sinkage import _solve  # noqa: E402
from diffterra._wheel_soil import _params, _vertical_force  # noqa: E402

ref = scipy_reference()   # the independent SciPy model

WHEEL = P.PAPER_WHEEL
SOIL = P.CLAY_W20
ANGLES = P.paper_angles("clay-w20", 5000.0)
N_CHECK = 12  # reference solves per row


def operating_points(size, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(2000.0, 9000.0, size), rng.uniform(0.0, 0.6, size)


def reference_points(loads, slips):
    idx = np.linspace(0, loads.size - 1, min(N_CHECK, loads.size)).astype(int)
    p = ref.params(WHEEL, SOIL, ANGLES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = np.array([ref.solve(loads[i], slips[i], *p)[:2] for i in idx])
    return idx, out[:, 0], out[:, 1]


def rel_errors(z, fx, check):
    idx, z_ref, fx_ref = check
    z = np.asarray(z, dtype=float)[idx]
    fx = np.asarray(fx, dtype=float)[idx]
    return (float(np.max(np.abs(z - z_ref) / np.abs(z_ref))),
            float(np.max(np.abs(fx - fx_ref) / np.abs(fx_ref))))


def cast(tree, dtype):
    return jax.tree.map(lambda x: jnp.asarray(x, dtype), tree)


#: (order, power) of the quadrature rules in the rows; order 12 is FAST_QUADRATURE, 32 the
#: default (given as numbers, so that a baseline checkout without the names runs them too)
RULES = ((8, 4), (12, 4), (16, 4), (32, 4))
QUICK_RULES = ((12, 4), (32, 4))
RULE_NAMES = {(8, 4): "order 8 (float32 rule)", (12, 4): "order 12 (fast rule)",
              (32, 4): "order 32 (default)"}


def diffterra_rows(sizes, rules, checks):
    rows = []
    for dtype in (jnp.float64, jnp.float32):
        params = cast((WHEEL, SOIL, ANGLES), dtype)
        for order, power in rules:
            quad = dt.Quadrature(order=order, power=power)

            def forward(p, w, s, quad=quad):
                sol = _solve(*p, w, s, quad, None, 60)
                return sol.sinkage, sol.drawbar_pull, sol.torque

            def jacobian(p, w, s, quad=quad):
                wheel, soil, angles = p
                x = jnp.stack([soil.kc, soil.kphi, soil.n, soil.c, soil.phi, soil.K,
                               angles.a0, angles.a1, angles.b0])

                def f(x):
                    so = dt.Soil(*(x[i] for i in range(6)))
                    an = dt.ContactAngles(x[6], x[7], x[8], angles.b1)
                    return jnp.stack(forward((wheel, so, an), w, s))

                return jax.jacfwd(f)(x)

            fwd = jax.jit(forward)
            jac = jax.jit(jacobian)
            for size in sizes:
                loads, slips = operating_points(size)
                w, s = jnp.asarray(loads, dtype), jnp.asarray(slips, dtype)
                t0 = time.perf_counter()
                z, fx, _ = jax.block_until_ready(fwd(params, w, s))
                compile_s = time.perf_counter() - t0
                t = timeit(fwd, params, w, s)
                tj = timeit(jac, params, w, s, repeat=3) if size <= 1000 else np.nan
                ez, efx = rel_errors(z, fx, checks[size])
                name = RULE_NAMES.get((order, power), f"order {order}")
                rows.append(dict(method=f"diffterra {name}", dtype=dtype.__name__,
                                 batch=size, solves_per_s=size / t, us_per_solve=1e6 * t / size,
                                 err_z=ez, err_fx=efx, jac_ratio=tj / t, compile_s=compile_s,
                                 jac_us=1e6 * tj / size))
                print(_fmt_row(rows[-1]), flush=True)
    return rows


def sharded_row(size, checks):
    devices = jax.devices()
    if len(devices) < 2:
        return []
    mesh = Mesh(np.array(devices), ("batch",))
    sharding = NamedSharding(mesh, PartitionSpec("batch"))
    loads, slips = operating_points(size)
    w = jax.device_put(jnp.asarray(loads), sharding)
    s = jax.device_put(jnp.asarray(slips), sharding)
    quad = dt.Quadrature()
    fn = jax.jit(lambda w, s: (lambda r: (r.sinkage, r.drawbar_pull))(
        _solve(WHEEL, SOIL, ANGLES, w, s, quad, None, 60)))
    t = timeit(fn, w, s)
    z, fx = fn(w, s)
    ez, efx = rel_errors(z, fx, checks[size])
    row = dict(method=f"diffterra default, sharded over {len(devices)} CPU devices",
               dtype="float64", batch=size, solves_per_s=size / t, us_per_solve=1e6 * t / size,
               err_z=ez, err_fx=efx, jac_ratio=np.nan, compile_s=np.nan)
    print(_fmt_row(row), flush=True)
    return [row]


def paper_grid_rows(sizes, checks):
    """Paper section 5.3: sweep z over 0.01–0.7 m in 2 mm steps, keep the closest Fz."""
    grid = jnp.arange(0.01, 0.7 + 1e-12, 0.002)
    quad = dt.Quadrature()
    grid = jnp.minimum(grid, WHEEL.radius)  # beyond the radius the model is not defined

    def solve_grid(w, s):
        wheel, soil, angles, (ww, ss) = _params(WHEEL, SOIL, ANGLES, w, s)
        zz = jnp.broadcast_to(grid, ww.shape + grid.shape)
        ex = lambda x: jnp.broadcast_to(x[..., None], zz.shape)  # noqa: E731
        fz = _vertical_force(jax.tree.map(ex, wheel), jax.tree.map(ex, soil),
                             jax.tree.map(ex, angles), zz, ex(ss), quad)
        k = jnp.argmin(jnp.abs(fz - ww[..., None]), axis=-1)
        z = grid[k]
        return z, dt.forces(WHEEL, SOIL, ANGLES, z, s).drawbar_pull

    fn = jax.jit(solve_grid)
    rows = []
    for size in sizes:
        loads, slips = operating_points(size)
        w, s = jnp.asarray(loads), jnp.asarray(slips)
        t = timeit(fn, w, s, repeat=3)
        z, fx = fn(w, s)
        ez, efx = rel_errors(z, fx, checks[size])
        rows.append(dict(method="paper grid search (2 mm steps)", dtype="float64", batch=size,
                         solves_per_s=size / t, us_per_solve=1e6 * t / size, err_z=ez,
                         err_fx=efx, jac_ratio=np.nan, compile_s=np.nan))
        print(_fmt_row(rows[-1]), flush=True)
    return rows


def scipy_row(checks, n=4, epsrel=1e-8):
    """Plain SciPy (quad + brentq) at a looser epsrel, one solve at a time, on n checked points."""
    loads, slips = operating_points(1000)
    idx, z_ref, fx_ref = (c[:n] for c in checks[1000])
    p = ref.params(WHEEL, SOIL, ANGLES)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = np.array([ref.solve(loads[i], slips[i], *p, epsrel=epsrel)[:2] for i in idx])
    t = (time.perf_counter() - t0) / n
    ez, efx = rel_errors(out[:, 0], out[:, 1], (np.arange(n), z_ref, fx_ref))
    row = dict(method=f"SciPy quad+brentq (epsrel {epsrel:g})", dtype="float64", batch=1,
               solves_per_s=1 / t, us_per_solve=1e6 * t, err_z=ez, err_fx=efx,
               jac_ratio=np.nan, compile_s=np.nan)
    print(_fmt_row(row), flush=True)
    return [row]


def dispatch_overhead_us():
    """Time of a trivial jitted call on two scalars: the floor under any single solve."""
    f = jax.jit(lambda a, b: a * b)
    x = jnp.asarray(0.5)
    return 1e6 * timeit(f, x, x)


COLUMNS = ("method", "dtype", "batch", "solves_per_s", "us_per_solve", "err_z", "err_fx",
           "jac_ratio", "compile_s")
HEAD = ("method", "dtype", "batch", "solves/s", "µs/solve", "rel err z", "rel err Fx",
        "Jacobian (9 params) / forward", "compile [s]")


def _num(x, fmt):
    return "–" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, fmt)


def _fmt_row(r):
    return " | ".join((r["method"], r["dtype"], f"{r['batch']:g}", _num(r["solves_per_s"], ".3g"),
                       _num(r["us_per_solve"], ".3g"), _num(r["err_z"], ".1e"),
                       _num(r["err_fx"], ".1e"), _num(r["jac_ratio"], ".2f"),
                       _num(r["compile_s"], ".1f")))


def baseline_rows(path, quick, rules=None):
    """This script's diffterra rows run against the diffterra of checkout `path`."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rows.json")
        cmd = [sys.executable, os.path.abspath(__file__), "--rows-json", out]
        env = dict(os.environ, PYTHONPATH=os.path.abspath(path))
        subprocess.run(cmd + (["--quick"] if quick else []) + (["--rules", rules] if rules else []),
                       check=True, env=env, cwd=path)
        with open(out) as f:
            return json.load(f)


def best_of(rounds):
    """Rows of several rounds merged row by row: the fastest forward and Jacobian times (the
    Jacobian ratio is the ratio of the two), the first round's compile time."""
    best = {}
    for rows in rounds:
        for r in rows:
            key = (r["method"], r["dtype"], r["batch"])
            if key not in best:
                best[key] = dict(r)
                continue
            b = best[key]
            b["us_per_solve"] = min(b["us_per_solve"], r["us_per_solve"])
            b["jac_us"] = np.fmin(b["jac_us"], r["jac_us"])
    for b in best.values():
        b["solves_per_s"] = 1e6 / b["us_per_solve"]
        b["jac_ratio"] = b["jac_us"] / b["us_per_solve"]
    return list(best.values())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="batch sizes 1 and 1e3, two rules")
    ap.add_argument("--baseline", help="path of another checkout, measured in the same run")
    ap.add_argument("--rounds", type=int, default=1,
                    help="measure the diffterra rows this many times (this tree and the "
                         "baseline in turn) and keep each row's best (timing noise ±30 %%)")
    ap.add_argument("--rules", default=None,
                    help="quadrature rules to run as order:power pairs, comma separated "
                         "(default: orders 8, 12, 16, 32 at power 4; --quick: 12 and 32)")
    ap.add_argument("--rows-json", help=argparse.SUPPRESS)   # the baseline's subprocess
    ap.add_argument("--out", default=os.path.join(HERE, "results", "bekker_wong.md"))
    args = ap.parse_args(argv)
    sizes = (1, 1000) if args.quick else (1, 1000, 100_000)
    rules = QUICK_RULES if args.quick else RULES
    if args.rules:
        try:
            rules = tuple(tuple(int(v) for v in r.split(":")) for r in args.rules.split(","))
        except ValueError:
            ap.error(f"--rules takes order:power pairs such as 10:4,12:4, got {args.rules!r}")
        if any(len(r) != 2 for r in rules):
            ap.error(f"--rules takes order:power pairs such as 10:4,12:4, got {args.rules!r}")
    print(f"diffterra from {os.path.dirname(os.path.dirname(dt.__file__))}; reference "
          "solves ...", flush=True)
    checks = {n: reference_points(*operating_points(n)) for n in sizes}
    if args.rounds < 1:
        ap.error(f"--rounds must be at least 1, got {args.rounds}")
    ours, theirs = [], []
    for k in range(1 if args.rows_json else args.rounds):
        print(f"round {k + 1} of {args.rounds}\n" + " | ".join(HEAD), flush=True)
        ours.append(diffterra_rows(sizes, rules, checks))
        if args.rows_json:
            with open(args.rows_json, "w") as f:
                json.dump(ours[0], f, default=float)
            return
        if args.baseline:
            print(f"baseline {args.baseline} ...", flush=True)
            theirs.append(baseline_rows(args.baseline, args.quick, args.rules))
    rows = best_of(ours)
    base = {(r["method"], r["dtype"], r["batch"]): r for r in best_of(theirs)}
    rows += sharded_row(sizes[-1], checks)
    rows += paper_grid_rows(sizes[:2], checks)
    rows += scipy_row(checks)
    overhead = dispatch_overhead_us()
    print(f"dispatch overhead of a trivial jitted call: {overhead:.1f} µs")
    head = HEAD + (("baseline µs/solve", "baseline / this", "baseline Jacobian / forward")
                   if base else ())
    cmd = ("python benchmarks/bench_bekker_wong.py" + (" --quick" if args.quick else "")
           + (f" --baseline {args.baseline}" if args.baseline else "")
           + (f" --rounds {args.rounds}" if args.rounds > 1 else "")
           + (f" --rules {args.rules}" if args.rules else "")
           + (f" --out {os.path.relpath(args.out, os.path.dirname(HERE))}"
              if args.out != os.path.join(HERE, "results", "bekker_wong.md") else ""))
    lines = ["# Bekker–Wong sinkage solve: speed against accuracy", "",
             f"Generated by `{cmd}` (this tree: commit {commit_of(os.path.dirname(HERE))}"
             + (f"; baseline: commit {commit_of(args.baseline)}" if base else "")
             + f") on {time.strftime('%Y-%m-%d')}. Machine: {os.cpu_count()} CPU cores, JAX "
             f"{jax.__version__}, devices {[d.platform for d in jax.devices()]}. Wheel "
             "r = 0.4154 m, b = 0.285 m, clay at 20 % moisture (paper Table 3/4), loads 2–9 kN, "
             f"slips 0–0.6. A trivial jitted call (two scalars) costs {overhead:.1f} µs here. "
             "Timing noise on this machine is about ±30 %"
             + (f"; each diffterra row is the best of {args.rounds} rounds (this tree and the "
                "baseline measured in turn)" if args.rounds > 1 else "") + ".", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = _fmt_row(r)
        if base:
            b = base.get((r["method"], r["dtype"], r["batch"]))
            cells += (" | " + " | ".join((_num(b["us_per_solve"], ".3g"),
                                          _num(b["us_per_solve"] / r["us_per_solve"], ".2f")
                                          + "×", _num(b["jac_ratio"], ".2f")))
                      if b else " | – | – | –")
        lines.append("| " + cells + " |")
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
