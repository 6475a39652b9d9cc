"""The calibration's stages: lab parameters, virtual bevameter, single-wheel tests and
their angles, the fits, the held-out prediction; `calibrate(plan)` runs them in order."""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time

import numpy as np

from ._plan import Plan

__all__ = ["Calibration", "calibrate"]


@dataclasses.dataclass(frozen=True)
class Calibration:
    """A finished calibration (SI units; angles in degrees in the rows, as in the CSV files).

    - `plan`: the `Plan` as a dict; `lab`: the soil's lab and Drucker–Prager parameters;
      `bevameter`: the plate runs and Bekker's regression (kc, kφ, n);
    - `wheel`, `heldout`: one row per single-wheel run (steady means, angles direct and from
      the images, run provenance), the fitted grid and the held-out conditions;
    - `fits`: {angles ("direct", "image"): {method ("linear", "joint"): parameters, standard
      errors, ...}}; `models`: the same fits' `inverse` models; `predictions`, `errors`: the
      models at the held-out runs and their relative errors, keyed "method/angles";
      `summary`: the mean errors; `fit_errors`, `fit_summary`: the same at the fitted grid;
    - `image_vs_direct`: the image path's mean |image − direct| angles [deg] and frames
      rejected (None without the image path); `timing_s`: wall time per stage [s];
    - `observations` ({"direct", "image"} → `inverse.Observations`), `plates`
      (`inverse.PlateCurves`): the fits' inputs; `scales`: the joint fits' residual scales
      (`measured_scales`: the runs' standard errors, column-keyed; None: the defaults);
      `summaries`: the summaries CSVs the wheel rows were read from (as given);
      `noise_floor`: {"heldout", "fit"}: the errors the runs' own standard errors alone give a
      perfect model (`noise_floor`; None without standard errors).

    `to_dict()` is the JSON record (`results.json`)."""

    plan: dict
    lab: dict
    bevameter: dict
    wheel: list
    heldout: list
    fits: dict
    predictions: dict
    errors: dict
    summary: dict
    fit_errors: dict
    fit_summary: dict
    image_vs_direct: dict | None
    timing_s: dict
    observations: dict
    plates: object
    models: dict
    scales: dict | None = None
    summaries: tuple = ()
    noise_floor: dict | None = None

    def to_dict(self) -> dict:
        """The JSON-ready record: every field but `observations`, `plates` and `models`
        (written as CSV beside it), non-finite numbers as None."""
        skip = ("observations", "plates", "models")
        return _jsonable({f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                          if f.name not in skip})


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _table_name(soil_name):
    """The paper's clay (Tables 3/4) behind an SPH soil preset: `clay-w20-lab` and
    `clay-w20-cap` (the same clay with Table 3 as printed, or with an assumed compaction cap)
    are `clay-w20`."""
    return soil_name.removesuffix("-lab").removesuffix("-cap")


def _lab(soil_name):
    """The SPH soil and where its strength comes from: Table 3's c, φ (lab), the paper's
    Abaqus cone from them (eqs. 21–23, Table 2) and the solver's plane-strain cone."""
    from .. import presets
    from .. import soil as dsoil
    from ..sph import SPH_SOILS

    sp = SPH_SOILS[soil_name]
    table = presets.soil(_table_name(soil_name))
    ps = dsoil.plane_strain_drucker_prager(float(sp.c), float(sp.phi), flow="non-dilatant")
    ab = dsoil.abaqus_drucker_prager(table.c, table.phi)
    return {"E_Pa": float(sp.E), "poisson": float(sp.poisson), "density_kg_m3": float(sp.density),
            "c_Pa": float(sp.c), "phi_deg": math.degrees(float(sp.phi)),
            "lab_c_Pa": float(table.c), "lab_phi_deg": math.degrees(float(table.phi)),
            "plane_strain_dp": {k: float(v) for k, v in dataclasses.asdict(ps).items()},
            "abaqus_dp": {k: float(v) for k, v in dataclasses.asdict(ab).items()},
            "cap_pressure_Pa": float(sp.cap_pressure),
            "compression_index": float(sp.compression_index) if float(sp.cap_pressure) > 0
            else None}


def _bevameter(plan, cache, bar):
    from inverse import PlateCurves, plate_regression

    from .. import sph

    runs = []
    for b in plan.plate_widths:
        runs.append(sph.plate_run(plan.soil, plate_width=b, spacing=plan.plate_spacing,
                                  rate=plan.plate_rate, max_sinkage=plan.plate_max_sinkage,
                                  cfl=plan.cfl,
                                  cache_dir=cache))
        bar()
    widths, z, p = [], [], []
    for b, r in zip(plan.plate_widths, runs):
        # points past one particle spacing (the plate is still seating before) with p > 0
        sel = (r.sinkage > plan.plate_spacing) & (r.pressure > 0)
        widths += [b] * int(sel.sum())
        z += list(r.sinkage[sel])
        p += list(r.pressure[sel])
    plates = PlateCurves.create(widths, z, p, source="SPH plate tests")
    kc, kphi, n, r2, warnings = plate_regression(plates)
    return plates, {"kc": kc, "kphi": kphi, "n": n, "r2_min": r2, "warnings": warnings,
                    "runs": [dict(r.summary, cached=r.cached) for r in runs]}


def image_angles(run):
    """Mean image-path angles [deg] over the accepted snapshots and the count accepted. Soil
    by any colour: on contour renders of the SPH field the loaded soil at the rim is not
    blue, and the paper's blue rule rejects nearly every frame. Exit point by the stress
    colours (`exit_rule="loaded"`), the definition the direct θr uses: the clay behind the
    wheel stays within a fraction of a millimetre of the rim, and the paper's geometric exit
    lands 11° behind the loaded one on these runs (benchmarks/results/vision.md). Rim band
    0.5 px: our renders have exact edges, and the 1.5 px default (for anti-aliased
    screenshots) reads θf / θr 0.3 / 0.1° further from the contact on SPH frames
    (benchmarks/results/frames.md)."""
    from .. import vision

    settings = vision.ExtractionSettings(soil_colour="any", exit_rule="loaded", rim_band_px=0.5)
    got = [(r.theta_f_deg, r.theta_m_deg, r.theta_r_deg)
           for r in run.image_angles(settings) if r.valid]
    mean = np.mean(got, axis=0) if got else np.full(3, np.nan)
    return tuple(float(a) for a in mean), len(got)


def _field_theta_m(run):
    """Mean over the snapshots of θm [deg] read from the soil's own radial stress next to the
    rim, centroid of its top 1/12 (`theta_m_rule="top_band"`) on the arc above the lowest of
    12 bands: the direct counterpart of the image's B (the hottest of 12 colour bands of the
    same field; `WheelRun.stress_angles`)."""
    got = [run.stress_angles(k)[1] for k in range(len(run.snapshots))]
    return float(np.nanmean(got)) if got else math.nan


#: {the observation's column: its standard error's column} (`sph.WheelRun.uncertainty`)
SE_COLUMNS = {"sinkage_m": "sinkage_se_m", "drawbar_pull_N": "drawbar_pull_se_N",
              "torque_Nm": "torque_se_Nm", "theta_f_deg": "theta_f_se_deg",
              "theta_m_deg": "theta_m_se_deg", "theta_r_deg": "theta_r_se_deg"}
#: the row keys a calibration takes from a run (or a summaries CSV)
_ROW_KEYS = ("sinkage_m", "drawbar_pull_N", "torque_Nm", "vertical_force_N", "theta_f_deg",
             "theta_m_deg", "theta_r_deg", "steady", "particles", "steps", "wall_s",
             "end_wall_displacement_m", "travel_m", *SE_COLUMNS.values())
_IMAGE_KEYS = ("image_theta_f_deg", "image_theta_m_deg", "image_theta_r_deg", "image_frames",
               "field_theta_m_deg")


def _wheel_rows(plan, conditions, cache, bar, image, progress=False, summaries=None):
    """One row per (load, slip) of `conditions`: from `summaries` ({(load, slip): summaries
    CSV row} of the plan's settings) where it has the condition (and the image angles when
    `image`), else from an SPH run (cached in `cache`)."""
    from .. import sph

    summaries = summaries or {}

    def usable(key):
        row = summaries.get(key)
        return row is not None and (not image or all(
            isinstance(row.get(k), (int, float)) and math.isfinite(row[k])
            for k in _IMAGE_KEYS[:3]))

    rows = []
    todo = [c for c in conditions if not usable((float(c[0]), float(c[1])))]
    # one batched (vmapped, device-sharded) rollout for the uncached runs of the sweep
    runs = dict(zip(todo, sph.wheel_runs(plan.soil, todo, **plan.wheel_settings(),
                                         cache_dir=cache, batch=plan.batch,
                                         progress=progress))) if todo else {}
    for load, slip in conditions:
        if (load, slip) not in runs:
            known = summaries[(float(load), float(slip))]
            row = {"load_N": load, "slip": slip, **{k: known.get(k, math.nan)
                                                    for k in _ROW_KEYS},
                   "cached": True, "from_summaries": True}
            if image:
                row.update({k: known[k] for k in _IMAGE_KEYS}, image_of=plan.wheel_snapshots,
                           image_s=0.0)
            rows.append(row)
            bar()
            continue
        run = runs[(load, slip)]
        s = run.summary
        row = {"load_N": load, "slip": slip, **{k: s.get(k, math.nan) for k in _ROW_KEYS},
               "cached": run.cached, "from_summaries": False}
        if image:
            t0 = time.perf_counter()
            (tf, tm, tr), ok = image_angles(run)
            row.update(image_theta_f_deg=tf, image_theta_m_deg=tm, image_theta_r_deg=tr,
                       image_frames=ok, image_of=len(run.snapshots),
                       image_s=time.perf_counter() - t0,
                       field_theta_m_deg=_field_theta_m(run))
        rows.append(row)
        bar()
    return rows


def measured_scales(rows) -> dict | None:
    """The joint fit's residual scales from the runs' own uncertainty: per quantity the root
    mean square over `rows` of the steady means' standard errors (`sph.WheelRun.uncertainty`),
    keyed by column as `inverse.scales_from_columns` takes them (m, N, N·m, degrees); the
    plates keep the default 1 %. None where a row lacks one (a run summarised before the
    standard errors existed): the fit then takes `inverse.DEFAULT_SCALES`."""
    out = {}
    for q, col in SE_COLUMNS.items():
        v = np.array([r.get(col, math.nan) for r in rows], float)
        if not len(v) or not np.all(np.isfinite(v) & (v > 0)):
            return None
        out[q] = float(np.sqrt(np.mean(v**2)))
    return out


def noise_floor(rows) -> dict | None:
    """The mean errors a perfect model would show against `rows` (the means' own noise):
    per quantity the mean over the rows of √(2/π)·SE/|value|, E|e|/|value| for a Gaussian
    error e of standard deviation SE (the runs' standard errors, `sph.WheelRun.uncertainty`),
    and "drawbar_pull_per_load": √(2/π)·SE/W, keyed as `Calibration.summary`. A held-out
    error at this level is the runs' scatter, not the model's; None where a row lacks a
    standard error."""
    if not rows or not all(math.isfinite(r.get(SE_COLUMNS[q], math.nan))
                           for r in rows for q in ("drawbar_pull_N", "torque_Nm", "sinkage_m")):
        return None
    mean_abs = math.sqrt(2 / math.pi)   # E|e| / SE for a Gaussian e

    def mean(q, scale):
        return float(np.mean([mean_abs * r[SE_COLUMNS[q]] / abs(r[scale]) for r in rows]))

    return {**{q: mean(q, q) for q in ("drawbar_pull_N", "torque_Nm", "sinkage_m")},
            "drawbar_pull_per_load": mean("drawbar_pull_N", "load_N")}


def _observations(rows, angles="direct"):
    from inverse import Observations

    from ..presets import PAPER_WHEEL

    pre = "" if angles == "direct" else "image_"
    col = lambda k: np.array([r[k] for r in rows], float)  # noqa: E731
    rad = lambda k: np.radians(col(pre + k))  # noqa: E731
    return Observations.create(
        col("load_N"), col("slip"), wheel=PAPER_WHEEL, sinkage=col("sinkage_m"),
        drawbar_pull=col("drawbar_pull_N"), torque=col("torque_Nm"),
        theta_f=rad("theta_f_deg"), theta_m=rad("theta_m_deg"), theta_r=rad("theta_r_deg"),
        group=[f"{r['load_N']:.0f} N" for r in rows], source=f"SPH wheel runs ({angles} angles)")


def _start(soil_name, lin=None):
    """Fixed parameters and the start of the joint fit. Fixed: c, φ from the lab (the SPH
    soil's), K from the paper's Table 3 (no lab test gives it). Start: the linear fit's
    a0, a1, b0 and plate kc, kφ, n where they are usable (inside the Wong–Reece ranges,
    kc/b + kφ > 0 at the wheel width), otherwise the paper's Tables 3 and 4 (5000 N)."""
    import diffterra as dt

    from .. import presets
    from ..sph import SPH_SOILS

    table = _table_name(soil_name)     # the paper's Tables 3/4 of the same clay
    paper, angles = presets.soil(table), presets.paper_angles(table, 5000.0)
    lab = SPH_SOILS[soil_name]
    soil = dt.Soil(kc=paper.kc, kphi=paper.kphi, n=paper.n, c=float(lab.c), phi=float(lab.phi),
                   K=paper.K)
    if lin is not None:
        p = lin.params
        if all(math.isfinite(p[k]) for k in ("a0", "a1", "b0")):
            a0 = min(max(p["a0"], 0.05), 0.9)
            a1 = min(max(p["a1"], 0.02), 0.95 - a0)
            angles = dt.ContactAngles(a0=a0, a1=a1, b0=min(max(p["b0"], -0.9), 0.0), b1=0.0)
        k_wheel = p["kc"] / presets.PAPER_WHEEL.width + p["kphi"]
        if all(math.isfinite(p[k]) for k in ("kc", "kphi", "n")) and k_wheel > 0 and p["n"] > 0:
            soil = dt.Soil(kc=p["kc"], kphi=p["kphi"], n=p["n"], c=soil.c, phi=soil.phi,
                           K=soil.K)
    return soil, angles


def _linear_model(lin, soil0):
    import diffterra as dt

    p = lin.params
    soil = dt.Soil(kc=p["kc"], kphi=p["kphi"], n=p["n"], c=soil0.c, phi=soil0.phi, K=soil0.K)
    return soil, dt.ContactAngles(a0=p["a0"], a1=p["a1"], b0=p["b0"], b1=p["b1"])


#: the pressure–sinkage parameters (paper eq. 1) a plate test gives
SINKAGE_LAW = ("kc", "kphi", "n")
#: the method name of the joint fit with Table 3's kc, kφ, n held fixed
TABLE3 = "joint-table3"


def _fits(obs, plates, soil_name, free="a0,a1,b0,kc,kphi,n", scales=None):
    """{method: fit}: "linear" (the paper's regression), "joint" (least squares on angles,
    traction, sinkage and plates, free `free`, residuals over `scales`: column-keyed as
    `measured_scales` gives them, None for `inverse.DEFAULT_SCALES`) and, where `free` holds
    any of kc, kφ, n and something else, TABLE3 (the joint fit with the paper's Table 3 kc,
    kφ, n fixed)."""
    import inverse
    from inverse._params import canonical

    fit_scales = inverse.scales_from_columns(scales) if scales else None

    out = {}
    lin = inverse.linear_fit(obs, plates)
    fixed, _ = _start(soil_name)
    out["linear"] = {"model": _linear_model(lin, fixed), "params": lin.params,
                     "r2": lin.r2, "warnings": lin.warnings}
    soil0, angles0 = _start(soil_name, lin)

    def joint(soil, names):
        res = inverse.fit(obs, plates, soil=soil, angles=angles0, free=names,
                          scales=fit_scales)
        return {"model": (res.soil, res.angles),
                "params": {k: res.params[k] for k in res.free},
                "stderr": {k: res.stderr[k] for k in res.free},
                "converged": bool(res.converged), "cost": float(res.cost),
                "reduced_chi2": float(res.reduced_chi2), "warnings": res.warnings}

    out["joint"] = joint(soil0, free)
    # the same fit with the pressure–sinkage law the paper measured on the real clay (Table 3's
    # kc, kφ, n held fixed): the perfectly plastic SPH soil's plates plateau at its bearing
    # capacity, so this separates what the wheel runs say from what the virtual plates say
    names = [k for k in canonical(free) if k not in SINKAGE_LAW]
    if names and len(names) < len(canonical(free)):
        out[TABLE3] = joint(fixed, ",".join(names))
    return out


def _predict(model, rows):
    import diffterra as dt

    from ..presets import PAPER_WHEEL

    soil, angles = model
    out = []
    for r in rows:
        try:
            sol = dt.solve(PAPER_WHEEL, soil, angles, r["load_N"], r["slip"], throw=False)
            ok = bool(np.asarray(sol.converged))
            pred = {"sinkage_m": float(sol.sinkage), "drawbar_pull_N": float(sol.drawbar_pull),
                    "torque_Nm": float(sol.torque)} if ok else None
        except ValueError:      # parameters outside the model's domain (e.g. kc/b + kφ ≤ 0)
            pred = None
        out.append(pred)
    return out


def _errors(preds, rows):
    """Relative errors |model − SPH| / |SPH| per row and quantity (NaN: no solution), and
    "drawbar_pull_per_load": |ΔDP| / W, the error of the drawbar-pull coefficient DP/W. The
    relative pull error is ill-conditioned where the pull crosses zero (a −7 N pull makes any
    model look 100 % off); DP/W stays finite there. It is reported beside, not instead of,
    the relative error the paper's 6.8–13.6 % are stated in."""
    errs = {}
    for q in ("drawbar_pull_N", "torque_Nm", "sinkage_m"):
        errs[q] = [abs(p[q] - r[q]) / abs(r[q]) if p is not None else math.nan
                   for p, r in zip(preds, rows)]
    errs["drawbar_pull_per_load"] = [
        abs(p["drawbar_pull_N"] - r["drawbar_pull_N"]) / r["load_N"] if p is not None
        else math.nan for p, r in zip(preds, rows)]
    return errs


def _means(errors):
    """{parameter set: {quantity: mean over the rows (NaN rows skipped; NaN where none
    is left)}}."""
    def mean(v):
        v = np.asarray(v, dtype=float)
        return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else math.nan

    return {k: {q: mean(v) for q, v in e.items()} for k, e in errors.items()}


def solved_rows(errors) -> dict:
    """{parameter set: (rows the model solves, rows)} of `Calibration.errors` or
    `fit_errors`: the means of `summary` / `fit_summary` skip the rows where Bekker–Wong with
    that parameter set has no solution (no sinkage carries the load, `dt.solve`'s
    `converged` false, or parameters outside the model's domain), so a mean over fewer rows
    than the table's must say so."""
    return {k: (int(np.sum(np.isfinite(e["drawbar_pull_N"]))), len(e["drawbar_pull_N"]))
            for k, e in errors.items()}


def _progress(total):
    done = [0]
    t0 = time.perf_counter()

    def bar(label="SPH runs"):
        done[0] += 1
        frac = done[0] / total
        el = time.perf_counter() - t0
        sys.stderr.write(f"\r{label} [{'#' * int(30 * frac):<30}] {done[0]}/{total}  "
                         f"{el:6.0f} s" + ("\n" if done[0] == total else ""))
        sys.stderr.flush()

    return bar


def calibrate(plan: Plan, *, cache_dir: str | None = None, progress: bool = True,
              summaries=None) -> Calibration:
    """Run the pipeline; returns a `Calibration` (stages, fits, held-out errors, timings, the
    observations, plate curves and fitted models).

    `summaries`: a wheel-run summaries CSV (or several; `benchmarks/results/wheel3d_grid_*.csv`,
    the format of `diffterra.calibrate._summaries`): the wheel conditions it holds with the
    plan's settings and this solver version are taken from it (their rows say
    `from_summaries`), the others run. A calibration on committed summaries needs no SPH
    wheel run.

    Computes in float64 and, like the rest of the library, leaves JAX's configuration to
    the caller: enable `jax_enable_x64` first (the CLI does); raises RuntimeError otherwise."""
    import jax

    if not jax.config.jax_enable_x64:
        raise RuntimeError("calibrate() computes in float64: call jax.config.update("
                           "'jax_enable_x64', True) before any JAX array is made (the CLI "
                           "python -m diffterra.calibrate does)")
    from inverse._params import canonical

    from .. import sph

    # the free set is checked before any SPH run (an unknown name would fail after hours)
    plan = dataclasses.replace(plan, free=",".join(canonical(plan.free)))
    cache = cache_dir or sph.default_cache_dir()
    n_runs = len(plan.plate_widths) + len(plan.loads) * len(plan.slips) + len(plan.heldout)
    bar = _progress(n_runs) if progress else (lambda *a: None)
    timing = {}
    t = time.perf_counter()
    lab = _lab(plan.soil)
    timing["lab"] = time.perf_counter() - t
    t = time.perf_counter()
    plates, bev = _bevameter(plan, cache, bar)
    timing["bevameter"] = time.perf_counter() - t
    t = time.perf_counter()
    known, paths = {}, []
    if summaries is not None:
        from ._summaries import matching, plan_settings, read_summaries

        paths = [summaries] if isinstance(summaries, (str, os.PathLike)) else list(summaries)
        known = matching([r for p in paths for r in read_summaries(p)], plan_settings(plan))
    grid = [(load, slip) for load in plan.loads for slip in plan.slips]
    rows = _wheel_rows(plan, grid, cache, bar, plan.image, progress, known)
    timing["wheel_tests"] = time.perf_counter() - t
    timing["image_path"] = float(sum(r.get("image_s", 0.0) for r in rows))
    t = time.perf_counter()
    heldout = _wheel_rows(plan, plan.heldout, cache, bar, False, progress, known)
    timing["heldout_tests"] = time.perf_counter() - t
    # the SPH runs' own wall times (also when this call loaded them from the cache)
    timing["sph_compute_plates"] = float(sum(r["wall_s"] for r in bev["runs"]))
    timing["sph_compute_wheel_grid"] = float(sum(r["wall_s"] for r in rows))
    timing["sph_compute_heldout"] = float(sum(r["wall_s"] for r in heldout))

    t = time.perf_counter()
    obs = {"direct": _observations(rows, "direct")}
    if plan.image:
        obs["image"] = _observations(rows, "image")
    scales = measured_scales(rows)
    fits = {angles: _fits(o, plates, plan.soil, plan.free, scales) for angles, o in obs.items()}
    timing["inversion"] = time.perf_counter() - t
    t = time.perf_counter()
    predictions, errors, fit_errors = {}, {}, {}
    for angles, by_method in fits.items():
        for method, f in by_method.items():
            key = f"{method}/{angles}"
            predictions[key] = _predict(f["model"], heldout)
            errors[key] = _errors(predictions[key], heldout)
            # in-sample: the same model at the fitted grid, the floor under the held-out error
            fit_errors[key] = _errors(_predict(f["model"], rows), rows)
    timing["prediction"] = time.perf_counter() - t
    angle_error = None
    if plan.image:
        d = np.array([[r[f"image_theta_{a}_deg"] - r[f"theta_{a}_deg"] for a in "fmr"]
                      for r in rows])
        angle_error = {f"theta_{a}_deg": float(np.nanmean(np.abs(d[:, i])))
                       for i, a in enumerate("fmr")}
        angle_error["theta_m_deg_vs_field"] = float(np.nanmean(
            [abs(r["image_theta_m_deg"] - r["field_theta_m_deg"]) for r in rows]))
        angle_error["frames_rejected"] = int(sum(r["image_of"] - r["image_frames"] for r in rows))
        angle_error["frames"] = int(sum(r["image_of"] for r in rows))

    def clean(f):
        return {k: v for k, v in f.items() if k != "model"}

    return Calibration(
        plan=dataclasses.asdict(plan), lab=lab, bevameter=bev, wheel=rows, heldout=heldout,
        fits={a: {m: clean(f) for m, f in by.items()} for a, by in fits.items()},
        predictions=predictions, errors=errors, summary=_means(errors), fit_errors=fit_errors,
        fit_summary=_means(fit_errors), image_vs_direct=angle_error, timing_s=timing,
        observations=obs, plates=plates, scales=scales,
        summaries=tuple(os.fspath(p) for p in paths),
        noise_floor={"heldout": noise_floor(heldout), "fit": noise_floor(rows)},
        models={a: {m: f["model"] for m, f in by.items()} for a, by in fits.items()})
