"""Wheel-run summaries as a small CSV: what a long grid of SPH wheel runs leaves behind, so a
calibration can be re-run from them on a machine without the run cache (hours of SPH).

One row per run: the condition, the steady means and verdict, the angles (direct and through
the image path), the run's settings and provenance (`COLUMNS`). `benchmarks/bench_wheel3d.py`
writes them (`benchmarks/results/wheel3d_grid_*.csv`); `calibrate(plan, summaries=...)` reads
the rows whose settings are the plan's (`plan_settings`) in place of running those conditions.
SI units; angles in degrees (the unit in the column name).
"""

from __future__ import annotations

import csv
import math

__all__ = ["COLUMNS", "plan_settings", "read_summaries", "summary_row", "write_summaries"]

#: the CSV's columns, in order (new columns are appended: older files stay readable)
COLUMNS = ("soil", "load_N", "slip", "steady", "steady_sinkage", "pull_trend_W_per_m",
           "heap_growth_ratio", "sinkage_m", "rut_depth_m", "berm_height_m", "drawbar_pull_N",
           "torque_Nm", "vertical_force_N", "theta_f_deg", "theta_m_deg", "theta_r_deg",
           "particles", "wall_particles", "steps", "wall_s", "spacing_m", "travel_m",
           "float32", "speed_m_s", "breadth_m", "depth_m", "side_walls", "solver_version",
           "pull_trend_se_W_per_m", "steady_from_s", "snapshots", "image_theta_f_deg",
           "image_theta_m_deg", "image_theta_r_deg", "image_frames", "field_theta_m_deg",
           "end_wall_displacement_m", "dim", "cfl", "frames", "heap_growth_se", "mass_scale",
           "h_ratio", "bin_ahead_m", "sinkage_se_m", "drawbar_pull_se_N", "torque_se_Nm",
           "theta_f_se_deg", "theta_m_se_deg", "theta_r_se_deg", "shorter_wall_s",
           "shorter_particle_steps")

def _default_ahead(dim: int) -> float:
    """The bin's soil ahead of the wheel's last position [m] of the paper's wheel by default
    in `dim` D (`sph.WHEEL_BIN_AHEAD_RADII`)."""
    from ..sph._scenes import WHEEL_BIN_AHEAD_RADII, WHEEL_RADIUS

    return WHEEL_BIN_AHEAD_RADII[dim] * WHEEL_RADIUS


#: what a row written before a column existed ran with (`sph.wheel_run`'s defaults then)
_DEFAULTS = {"snapshots": 8, "dim": 3, "cfl": 0.2, "frames": 40, "mass_scale": 1.0,
             "h_ratio": 1.3}


def soil_label(name: str, flow_stress_ratio: float | None = None) -> str:
    """The CSV's soil label of an SPH soil preset: its name and its 3D cone's Kt (the
    preset's, or `flow_stress_ratio` for a run with another)."""
    from ..sph import SPH_SOILS

    kt = SPH_SOILS[name].flow_stress_ratio if flow_stress_ratio is None else flow_stress_ratio
    return f"{name} (Kt {float(kt):g})"


def plan_settings(plan) -> dict:
    """The columns a row must hold to stand for a wheel run of `plan` (a `Plan`): soil,
    spacing, speed, precision, snapshots, CFL, dimension, the paper's bin (570 × 300 mm,
    rough walls) and the mass scaling in 3D, this solver version, and under `travels` the
    (travel_m, frames) pairs the plan's runs try until steady (`Plan.wheel_travels`; which
    row of a condition stands for it: `matching`)."""
    from ..sph import SOLVER_VERSION

    out = dict(soil=soil_label(plan.soil), spacing_m=plan.wheel_spacing,
               speed_m_s=plan.wheel_speed, travels=plan.wheel_travels(), float32=plan.float32,
               snapshots=plan.wheel_snapshots, cfl=plan.wheel_cfl, dim=plan.dim,
               solver_version=SOLVER_VERSION)
    if plan.dim == 3:
        out.update(breadth_m=0.57, depth_m=0.3, side_walls="dummy",
                   mass_scale=float(plan.wheel_mass_scale), bin_ahead_m=_default_ahead(3))
    return out


def shorter_costs(summary: dict) -> tuple:
    """(wall time [s], particle-steps) of the shorter runs tried before the run of `summary`
    (`summary["shorter_travels"]`, `sph.wheel_runs`): 0 for a run steady at its first
    travel, NaN where a shorter run's record lacks them (particle-steps: soil and wall
    particles × steps)."""
    shorter = summary.get("shorter_travels", [])
    wall = sum(r.get("wall_s", math.nan) for r in shorter)
    steps = sum((r.get("particles", math.nan) + r.get("wall_particles", math.nan))
                * r.get("steps", math.nan) for r in shorter)
    return float(wall), float(steps)


def summary_row(run, soil: str, *, image: bool = True) -> dict:
    """One CSV row of a `sph.WheelRun` (`soil`: the preset's name): the summary, the run's
    settings from its parameters and, with `image`, the image path's mean angles over the
    snapshots (`image_angles`) and the soil field's θm next to the rim."""
    from ..sph import SOLVER_VERSION
    from ..sph._runs import KEYLESS_AHEAD_RADII
    from ..sph._solver import H_RATIO
    from ._pipeline import _field_theta_m, image_angles

    p, s = run.params, run.summary
    row = dict(soil=soil_label(soil), load_N=float(p["load"]), slip=float(p["slip"]),
               spacing_m=float(p["spacing"]), speed_m_s=float(p["speed"]),
               travel_m=float(p["travel"]), float32=bool(p["float32"]),
               frames=int(p["frames"]), snapshots=int(p["snapshots"]), cfl=float(p["cfl"]),
               dim=run.dim, solver_version=SOLVER_VERSION,
               breadth_m=float(p.get("breadth", math.nan)), depth_m=float(p["depth"]),
               side_walls=p.get("side_walls", "dummy" if run.dim == 3 else ""),
               mass_scale=float(p.get("mass_scale", 1.0)),
               h_ratio=float(p.get("h_ratio", H_RATIO)),
               bin_ahead_m=float(p.get("ahead", KEYLESS_AHEAD_RADII * float(p["radius"]))))
    row.update({k: s.get(k, math.nan) for k in COLUMNS if k not in row})
    row["shorter_wall_s"], row["shorter_particle_steps"] = shorter_costs(s)
    if image and run.snapshots:
        (tf, tm, tr), ok = image_angles(run)
        row.update(image_theta_f_deg=tf, image_theta_m_deg=tm, image_theta_r_deg=tr,
                   image_frames=ok, field_theta_m_deg=_field_theta_m(run))
    return row


def _parse(value: str):
    if value in ("True", "False"):
        return value == "True"
    if value == "":
        return math.nan
    try:
        number = float(value)
    except ValueError:
        return value
    return int(number) if number.is_integer() and "." not in value and "e" not in value \
        else number


def read_summaries(path) -> list:
    """The rows of a summaries CSV as dicts of numbers, booleans and strings (missing cells
    NaN; columns the file predates at what runs then used)."""
    from ..sph._runs import KEYLESS_AHEAD_RADII
    from ..sph._scenes import WHEEL_RADIUS

    with open(path, newline="") as f:
        rows = [{k: _parse(v) for k, v in raw.items() if k in COLUMNS}
                for raw in csv.DictReader(f)]
    for row in rows:
        for k, v in _DEFAULTS.items():
            row.setdefault(k, v)
        # a row older than the column ran in the bin of the runs keyed without `ahead`
        row.setdefault("bin_ahead_m", KEYLESS_AHEAD_RADII * WHEEL_RADIUS)
    return rows


def write_summaries(path, rows) -> None:
    """Write `rows` (dicts with `COLUMNS` keys; others ignored) as a summaries CSV."""
    with open(path, "w", newline="") as f:
        wr = csv.DictWriter(f, COLUMNS, extrasaction="ignore")
        wr.writeheader()
        wr.writerows(rows)


def matching(rows, settings: dict) -> dict:
    """{(load [N], slip): row} of the `rows` that hold every value of `settings`.

    `settings["travels"]` (where given: `plan_settings`) lists the (travel [m], frames) a run
    tries in turn until steady (`sph.wheel_travels`): a row matches at any of them, and of a
    condition's matching rows the one that stands for the run is what the run would return:
    the shortest steady one, else one at the longest travel; a condition with only rows that
    are not steady, short of the longest travel, has none (its run goes on longer)."""

    def same(a, b):
        if isinstance(b, float) and isinstance(a, (int, float)) and not isinstance(a, bool):
            return math.isclose(float(a), b, rel_tol=1e-9, abs_tol=1e-12)
        return a == b

    settings = dict(settings)
    travels = settings.pop("travels", None)

    def stage(r):   # the row's place in the travels, None where it has none of them
        if travels is None:
            return 0
        for k, (travel, frames) in enumerate(travels):
            if same(r.get("travel_m"), float(travel)) and same(r.get("frames"), int(frames)):
                return k
        return None

    found = {}   # {(load, slip): {stage: row}}, a later row of the same stage winning
    for r in rows:
        k = stage(r)
        if k is not None and all(same(r.get(key), v) for key, v in settings.items()):
            found.setdefault((float(r["load_N"]), float(r["slip"])), {})[k] = r
    last = 0 if travels is None else len(travels) - 1
    out = {}
    for key, by_stage in found.items():
        ordered = [by_stage[k] for k in sorted(by_stage)]
        steady = [r for r in ordered if r.get("steady") is True]
        pick = steady[0] if steady else by_stage.get(last)
        if pick is not None:
            out[key] = pick
    return out
