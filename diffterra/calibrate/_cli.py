"""`python -m diffterra.calibrate`: the command line of the calibration."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

from ._pipeline import calibrate, solved_rows
from ._plan import Plan, plan_for
from ._report import write_outputs

__all__ = ["main"]


def main(argv=None) -> int:
    """Parse `argv` (default sys.argv), run the calibration, write its outputs; returns 0."""
    from .._compilation_cache import enable_compilation_cache
    from ..sph import SPH_SOILS

    enable_compilation_cache()

    from .. import calibrate as package

    ap = argparse.ArgumentParser(prog="python -m diffterra.calibrate",
                                 description=package.__doc__.splitlines()[0])
    ap.add_argument("--soil", default="clay-w20",
                    choices=sorted(k for k in SPH_SOILS if k.startswith("clay")),
                    help="SPH soil: the paper's simulated clays (Table 2 cone), the -lab "
                         "variants (Table 3 Mohr-Coulomb as printed) or the -cap variants "
                         "(simulated clay with an assumed compaction cap)")
    ap.add_argument("--quick", action="store_true",
                    help="coarse version (dx 40 mm wheels): a few minutes on 2 cores")
    ap.add_argument("--wheel-spacing", type=float, metavar="M",
                    help="particle spacing of the wheel runs [m] (default 0.02; 0.014 is "
                         "converged within 1 %% in sinkage on the 15 %% clay, where 0.02 reads "
                         "it 7-8 %% low, at 2.6-3x the run time: benchmarks/results/"
                         "resolution*.md)")
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2,
                    help="the wheel runs in 2D plane strain or in 3D (half the paper's bin "
                         "against a symmetry plane, dx 30 mm, float32, 0.222 m/s, 1.5 m, rerun "
                         "up to 2.5 m until steady: "
                         "CFL 0.3, each soil's mass scaling (x 8 on clay-w20, x 12 on "
                         "clay-w15), 1.5 radii of soil ahead: 2.6e8 particle-steps, about 9 "
                         "minutes a run on 2 cores at 5e5 particle-steps/s, "
                         "benchmarks/results/wheel3d_grid.md)")
    ap.add_argument("--summaries", nargs="+", metavar="CSV",
                    help="wheel-run summaries (benchmarks/results/wheel3d_grid.csv and "
                         "wheel3d_heldout.csv, as bench_wheel3d.py writes them): the "
                         "conditions they hold with this plan's settings are not re-run")
    ap.add_argument("--out", default="calibration", help="output directory (report.md, ...)")
    ap.add_argument("--cache", help="SPH run cache (default: diffterra.sph.default_cache_dir())")
    ap.add_argument("--no-image", action="store_true", help="skip the image path")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--batch", choices=("auto", "always", "never"), default="auto",
                    help="run the uncached SPH wheel tests as one batched rollout (vmapped, "
                         "split over the devices): auto = on a GPU/accelerator only (on CPU "
                         "the batch measured slower than one at a time)")
    ap.add_argument("--free", default=Plan.free,
                    help="the joint fit's free parameters, comma separated, from a0,a1,b0,b1,"
                         "kc,kphi,n,c,phi,K (default: %(default)s; the others stay at the lab "
                         "values and the paper's K)")
    args = ap.parse_args(argv)
    from inverse._params import canonical

    try:
        free = ",".join(canonical(args.free))
    except ValueError as err:
        ap.error(f"--free: {err}")
    if args.wheel_spacing is not None and not 0.002 <= args.wheel_spacing <= 0.1:
        ap.error(f"--wheel-spacing: {args.wheel_spacing} m is outside 0.002–0.1 m")
    if args.quick and args.dim == 3:
        ap.error("--quick runs the 2D quick plan: leave out --dim 3")
    plan = dataclasses.replace(plan_for(args.soil, quick=args.quick, image=not args.no_image,
                                        dim=args.dim),
                               batch={"auto": None, "always": True, "never": False}[args.batch],
                               free=free)
    if args.wheel_spacing is not None:
        plan = dataclasses.replace(plan, wheel_spacing=args.wheel_spacing)
    import jax

    jax.config.update("jax_enable_x64", True)   # the CLI computes in float64
    t0 = time.perf_counter()
    result = calibrate(plan, cache_dir=args.cache, progress=not args.quiet,
                       summaries=args.summaries)
    write_outputs(result, args.out)
    print(f"wrote {os.path.join(args.out, 'report.md')} ({time.perf_counter() - t0:.0f} s)")
    for where, key, errors in (("held-out", "summary", result.errors),
                               ("in-sample", "fit_summary", result.fit_errors)):
        solved = solved_rows(errors)
        for k, v in getattr(result, key).items():
            n, rows = solved.get(k, (0, 0))
            of = f"; solved at {n} of {rows} rows" if n < rows else ""
            pct = {q: "n/a" if not math.isfinite(e) else f"{100 * e:.1f} %"
                   for q, e in v.items()}
            print(f"  {where} mean relative error, {k:16s}: drawbar pull "
                  f"{pct['drawbar_pull_N']}, torque {pct['torque_Nm']}, "
                  f"sinkage {pct['sinkage_m']} (|ΔDP|/W {pct['drawbar_pull_per_load']}{of})")
    return 0

