"""SPH solver throughput, cost of forward-mode derivatives, and time to a steady wheel result.

Rows, one run, this machine:
- particle-steps per second of `diffterra.sph.advance` (cell-list neighbours, rebuild every 10
  steps) on geostatic soil bins of about 2k to 50k particles, float32 and float64;
- the same step with dense neighbours (every particle a neighbour of every other: the naive
  implementation), at the smallest size, as the in-run baseline;
- jvp of a short plate run w.r.t. (c, φ, E) against the forward run (time ratio) and its
  error against central finite differences;
- `--wheel`: the time to a steady single-wheel result (20 % clay, 5000 N, slip 0.2) at the
  2D default settings (`python -m diffterra.sph wheel --dim 2`: dx 20 mm, 0.5 m/s, CFL 0.2,
  float64, 0.8 m travel) and with each cheaper setting, with the change of sinkage, drawbar pull and
  torque against the default run (the error that goes with each speed-up);
- peak resident memory of the process.

    python benchmarks/bench_sph.py [--quick] [--wheel] [--out benchmarks/results/sph.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _report import sph_throughput, write_report  # noqa: E402

from diffterra import sph  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CLAY = sph.SPH_SOILS["clay-w20"]


throughput = sph_throughput   # the harness's (shared with the studies)


def dense_throughput(scene, steps=20):
    """The same step with every particle a neighbour of every other (no cell list)."""
    cfg = dataclasses.replace(scene.cfg, capacity=scene.cfg.n - 1)
    n = cfg.n
    idx = np.arange(n)
    full = np.array([np.delete(idx, i) for i in range(n)], dtype=np.int32)
    state = dataclasses.replace(scene.state, nbr=jnp.asarray(full))
    f = jax.jit(lambda s: jax.lax.fori_loop(0, steps, lambda i, s: sph.step(s, scene.soil, cfg),
                                            s))
    jax.block_until_ready(f(state).x)
    t0 = time.perf_counter()
    jax.block_until_ready(f(state).x)
    dt = time.perf_counter() - t0
    return n * steps / dt, dt / steps


def jvp_cost(steps=200):
    sc = sph.plate_test(CLAY, plate_width=0.06, rate=0.5, max_sinkage=0.02, spacing=0.01,
                        bin_width=0.24, depth=0.12, settle=0.0)

    def force(soil):
        return sph.advance(sc.state, soil, sc.cfg, steps).body.force[1]

    f = jax.jit(force)
    jax.block_until_ready(f(sc.soil))
    t0 = time.perf_counter()
    jax.block_until_ready(f(sc.soil))
    t_fwd = time.perf_counter() - t0
    tangent = jax.tree_util.tree_map(jnp.zeros_like, sc.soil)
    rows = []
    for name in ("c", "phi", "E"):
        tan = dataclasses.replace(tangent, **{name: jnp.asarray(1.0)})
        g = jax.jit(lambda s, t: jax.jvp(force, (s,), (t,)))
        jax.block_until_ready(g(sc.soil, tan))
        t0 = time.perf_counter()
        _, d = jax.block_until_ready(g(sc.soil, tan))
        t_jvp = time.perf_counter() - t0
        x0 = float(getattr(sc.soil, name))
        h = 1e-3 * x0
        fd = (float(f(sc.soil.replace(**{name: x0 + h})))
              - float(f(sc.soil.replace(**{name: x0 - h})))) / (2 * h)
        rows.append((name, t_jvp / t_fwd, float(d), fd))
    return t_fwd, rows


WHEEL_LOAD = 5000.0   # N
WHEEL_SETTINGS = [
    ("default (dx 20 mm, 0.5 m/s, CFL 0.2, float64, 0.8 m)", {}),
    ("float32", {"float32": True}),
    ("CFL 0.3", {"cfl": 0.3}),
    ("float32, CFL 0.3", {"float32": True, "cfl": 0.3}),
    ("float32, CFL 0.3, travel 0.5 m", {"float32": True, "cfl": 0.3, "travel": 0.5}),
    ("CFL 0.1 (time-step reference)", {"cfl": 0.1}),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="sizes up to ~8k particles only")
    ap.add_argument("--wheel", action="store_true",
                    help="also time wheel runs at the default and cheaper settings (~10 min)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "sph.md"))
    args = ap.parse_args(argv)

    sizes = [(0.5, 0.4), (1.0, 0.8), (1.6, 1.25), (2.5, 2.0)]
    if args.quick:
        sizes = sizes[:2]
    rows = []
    for width, depth in sizes:
        for dtype in (jnp.float32, jnp.float64):
            sc = sph.geostatic_bin(CLAY, width=width, depth=depth, spacing=0.01, dtype=dtype)
            rate, per_step, flags = throughput(sc)
            rows.append((sc.cfg.n, dtype.__name__, rate, per_step, flags))
            print(f"N={sc.cfg.n:6d} {dtype.__name__}: {rate:.3e} particle-steps/s "
                  f"({1e3 * per_step:.2f} ms/step) flags={flags}")
    small = sph.geostatic_bin(CLAY, width=0.5, depth=0.4, spacing=0.01, dtype=jnp.float32)
    dense_rate, dense_step = dense_throughput(small)
    cell_rate = rows[0][2]
    print(f"dense baseline N={small.cfg.n}: {dense_rate:.3e} particle-steps/s; "
          f"cell list {cell_rate / dense_rate:.1f}x faster")
    t_fwd, jvps = jvp_cost()
    for name, ratio, d, fd in jvps:
        print(f"jvp d/d{name}: {ratio:.2f}x forward; jvp {d:.5e} FD {fd:.5e}")
    wheel = []
    if args.wheel:
        for label, kw in WHEEL_SETTINGS:
            run = sph.wheel_run("clay-w20", load=WHEEL_LOAD, slip=0.2, **kw)
            wheel.append((label, kw, run.summary))
            print(f"wheel {label}: {run.summary['wall_s']:.0f} s, "
                  f"z {1e3 * run.summary['sinkage_m']:.1f} mm, "
                  f"DP {run.summary['drawbar_pull_N']:.0f} N, steady {run.summary['steady']}")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    lines = ["# SPH solver benchmark", "",
             f"Generated by `python benchmarks/bench_sph.py{' --quick' if args.quick else ''}"
             f"{' --wheel' if args.wheel else ''}` on "
             f"{platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} CPU cores, JAX {jax.__version__} on "
             f"{jax.devices()[0].platform}, {time.strftime('%Y-%m-%d')}.", "",
             "Geostatic soil bins (20 % clay, dx = 10 mm, walls included in N), 200 steps after "
             "warm-up, best of 2; neighbour list rebuilt every 10 steps.", "",
             "| particles N | dtype | particle-steps/s | ms/step | flags |",
             "|---:|---|---:|---:|---|"]
    for n, dt_name, rate, per_step, flags in rows:
        lines.append(f"| {n} | {dt_name} | {rate:.3e} | {1e3 * per_step:.2f} | {flags} |")
    lines += ["", f"Dense-neighbour baseline (same step, all pairs), N = {small.cfg.n}, float32: "
              f"{dense_rate:.3e} particle-steps/s; the cell list is "
              f"**{cell_rate / dense_rate:.1f}×** faster at that size.", "",
              "Forward-mode derivatives of the plate reaction after 200 steps (600 particles): "
              f"forward {1e3 * t_fwd:.0f} ms.", "",
              "| parameter | jvp time / forward | jvp | central FD |", "|---|---:|---:|---:|"]
    for name, ratio, d, fd in jvps:
        lines.append(f"| {name} | {ratio:.2f} | {d:.5e} | {fd:.5e} |")
    if wheel:
        ref = wheel[0][2]
        lines += ["", "Time to a steady single-wheel result (`diffterra.sph.wheel_run`, 20 % clay, "
                  "5000 N, slip 0.2, paper wheel; wall time includes compilation). Δ: change "
                  "against the default run, relative (drawbar pull: as a share of the load W, the "
                  "pull being close to zero here). The CFL 0.1 row is the time-step reference: "
                  "its Δ is the default's own time-step error.", "",
                  "| settings | particles | steps | wall [s] | sinkage [mm] | drawbar pull [N] | "
                  "torque [N·m] | θf / θm / θr [deg] | Δ sinkage | Δ pull / W | Δ torque | "
                  "steady |", "|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---|"]
        for label, _, s_ in wheel:
            rel = {k: (s_[k] - ref[k]) / abs(ref[k]) for k in ("sinkage_m", "torque_Nm")}
            rel["drawbar_pull_N"] = (s_["drawbar_pull_N"] - ref["drawbar_pull_N"]) / WHEEL_LOAD
            lines.append(
                f"| {label} | {s_['particles']} | {s_['steps']} | {s_['wall_s']:.0f} | "
                f"{1e3 * s_['sinkage_m']:.1f} | {s_['drawbar_pull_N']:.0f} | "
                f"{s_['torque_Nm']:.0f} | {s_['theta_f_deg']:.1f} / {s_['theta_m_deg']:.1f} / "
                f"{s_['theta_r_deg']:.1f} | {100 * rel['sinkage_m']:+.1f} % | "
                f"{100 * rel['drawbar_pull_N']:+.1f} % | {100 * rel['torque_Nm']:+.1f} % | "
                f"{s_['steady']} |")
    lines += ["", f"Peak resident memory of the benchmark process: {peak_mb:.0f} MB.", "",
              "Targets (issue): ≥ 1e6 particle-steps/s float32 on 2 cores; a steady wheel "
              "result in ≤ 60 s on CPU; ≥ 1e8 on an H100 (no GPU in this run)."]
    write_report(lines, args.out, echo=False)


if __name__ == "__main__":
    main()
