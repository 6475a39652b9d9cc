"""The invert CLI's embedded default dataset from a calibration (maintainers:
`python scripts/export_default_dataset.py`)."""

from __future__ import annotations

import json
import os
import time

from ._pipeline import _observations, _start
from ._plan import _command
from ._report import _simulated_breadth_mm

__all__ = ["write_default_dataset"]


def write_default_dataset(result, out_dir, summaries=None):
    """The embedded default dataset of `python -m diffterra.invert` from a calibration:
    `default_observations.csv` (the wheel grid, direct angles), `default_plates.csv` (the SPH
    plate points the bevameter regression used), `default_heldout.csv` and
    `default_dataset.json` (provenance, the joint fit's start and fixed values, the free
    parameters, the residual scales the runs' standard errors give; no truth: these are
    virtual measurements). `summaries`: the summaries CSVs the calibration read its wheel
    runs from (named in the command that regenerates the dataset)."""
    import inverse
    from inverse._params import as_dict

    from ..sph import SOLVER_VERSION

    plan = result.plan
    os.makedirs(out_dir, exist_ok=True)
    inverse.write_observations(os.path.join(out_dir, "default_observations.csv"),
                               result.observations["direct"])
    inverse.write_plates(os.path.join(out_dir, "default_plates.csv"), result.plates)
    inverse.write_observations(os.path.join(out_dir, "default_heldout.csv"),
                               _observations(result.heldout, "direct"))
    start = as_dict(*_start(plan["soil"], None))
    wheel = f"{len(result.wheel)} runs: loads {', '.join(f'{w:g}' for w in plan['loads'])} N"
    command = ("python scripts/export_default_dataset.py"
               + _command(plan).removeprefix("python -m diffterra.calibrate")
               + ("" if not summaries else " --summaries " + " ".join(
                   os.path.relpath(p) if os.path.isabs(p) else p for p in summaries)))
    meta = {
        "provenance": (
            f"SPH virtual tests (diffterra.sph, solver version {SOLVER_VERSION}, "
            f"{time.strftime('%Y-%m-%d')}): soil {plan['soil']} (the paper's simulated 20 % "
            "clay, see diffterra/sph/_material.py), "
            + ("3D (half the paper's 570 × 300 mm bin, "
               f"{_simulated_breadth_mm(plan):g} mm across as simulated, against a symmetry "
               "plane, float32, "
               f"inertia scaled × {plan.get('wheel_mass_scale', 1.0):g})"
               if plan.get("dim", 2) == 3 else "2D plane strain")
            + f", rigid paper wheel r = 0.4154 m, b = 0.285 m, {wheel} × slips "
            f"{', '.join(f'{s:g}' for s in plan['slips'])}, dx = {plan['wheel_spacing']:g} m, "
            f"{plan['wheel_travel']:g} m of travel at {plan['wheel_speed']:g} m/s in "
            f"{plan['wheel_frames']} frames"
            + (f" (rerun with 0.5 m more, frames in proportion, up to "
               f"{plan['wheel_max_travel']:g} m until steady)"
               if (plan.get("wheel_max_travel") or 0) > plan["wheel_travel"] else "")
            + "; steady "
            "means of sinkage, drawbar pull, torque over each run's steady window, the "
            "rim-contact-force angles (2 % threshold) averaged over the last "
            f"{plan['wheel_snapshots']} frames"
            + ("; residual scales: the runs' standard errors (root mean square)"
               if result.scales else "") + "; strip plates at "
            f"{', '.join(f'{b:g}' for b in plan['plate_widths'])} m, dx = "
            f"{plan['plate_spacing']:g} m. Virtual, not measured; no known truth. "
            f"Regenerate with `{command}`."),
        "command": command,
        "solver_version": SOLVER_VERSION,
        "start": start,
        "free": plan["free"].split(","),
    }
    if result.scales:   # the runs' measured uncertainty (`measured_scales`), column-keyed
        meta["scales"] = {**result.scales, "pressure_Pa": inverse.DEFAULT_SCALES["pressure"]}
    with open(os.path.join(out_dir, "default_dataset.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
