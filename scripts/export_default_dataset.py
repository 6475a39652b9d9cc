"""Maintainers: regenerate the embedded default dataset of `python -m diffterra.invert`
(`diffterra/data/default_*.csv`, `default_dataset.json`) from a virtual calibration.

    python scripts/export_default_dataset.py [--soil clay-w20] [--quick] [--dim 3]
        [--summaries CSV ...] [--wheel-spacing M] [--free a0,a1,b0,kc,kphi,n] [--cache DIR]
        [--out diffterra/data] [--report DIR]

Runs `diffterra.calibrate` with the plan these options give (the SPH runs load from the run
cache when they are there), writes its report to `--report` (default `calibration/`) and the
dataset to `--out`. Users calibrate with `python -m diffterra.calibrate`; this script only
replaces the package's data.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

import jax

from diffterra import calibrate
from diffterra.calibrate._export import write_default_dataset

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soil", default="clay-w20")
    ap.add_argument("--quick", action="store_true", help="the quick plan (for trying it)")
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2,
                    help="the wheel runs' dimension (3: the 3D plan, `calibrate.plan_for`)")
    ap.add_argument("--summaries", nargs="+", metavar="CSV",
                    help="committed wheel-run summaries the plan's conditions are read from "
                         "(benchmarks/results/wheel3d_grid.csv, wheel3d_heldout.csv)")
    ap.add_argument("--wheel-spacing", type=float, metavar="M")
    ap.add_argument("--free", default=calibrate.Plan.free)
    ap.add_argument("--cache", help="SPH run cache (default: diffterra.sph.default_cache_dir())")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "diffterra", "data"),
                    help="where the dataset goes (default: the package's data directory)")
    ap.add_argument("--report", default="calibration", help="the calibration's report directory")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    plan = dataclasses.replace(calibrate.plan_for(args.soil, quick=args.quick, dim=args.dim),
                               free=args.free)
    if args.wheel_spacing is not None:
        plan = dataclasses.replace(plan, wheel_spacing=args.wheel_spacing)
    result = calibrate.calibrate(plan, cache_dir=args.cache, summaries=args.summaries)
    calibrate.write_outputs(result, args.report)
    write_default_dataset(result, args.out, summaries=args.summaries)
    print(f"wrote the default dataset to {os.path.normpath(args.out)} and the report to "
          f"{args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
