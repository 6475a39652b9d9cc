"""Virtual calibration, end to end: lab parameters → SPH tests → angles and traction →
inversion → held-out prediction.

    python -m diffterra.calibrate --soil clay-w20 [--quick] [--wheel-spacing M] [--out DIR]
                                  [--cache DIR]

1. Lab parameters (c, φ, E, ν, density; `diffterra.sph.SPH_SOILS`) → Drucker–Prager
   (`diffterra.soil`: the solver's plane-strain match and the paper's Table 2 form).
2. Virtual bevameter: SPH strip-plate tests at two widths → kc, kφ, n (Bekker's regression).
3. Virtual single-wheel tests on the paper's grid (slip 0.1–0.4 × load 5000/7000 N): steady
   sinkage, drawbar pull, torque; θf, θm, θr read directly from the rim contact forces and
   through the paper's image path (`diffterra.vision`) on the snapshots of the steady window.
4. Inversion: the paper's linear fit (eqs. 29–30 + plates) and the joint least-squares fit
   (`inverse.fit`), each with the direct and with the image angles.
5. Prediction at held-out conditions (fresh SPH runs not used in any fit): Bekker–Wong with
   each parameter set against SPH; relative drawbar-pull, torque and sinkage errors.
6. Report: `report.md` with plots, `results.json`, the observations as CSV (the format of
   `python -m diffterra.invert --data`).

SPH runs are cached on disk by their parameters (`--cache`, default
`diffterra.sph.default_cache_dir()`), so an interrupted or repeated calibration skips the runs
already done. SI units throughout (m, N, N·m, Pa); angles in degrees in files and tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

__all__ = ["Plan", "calibrate", "main", "plan_for"]


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a calibration runs (static). Spacings [m], loads [N], slips [-], widths [m]."""

    soil: str = "clay-w20"
    wheel_spacing: float = 0.02
    wheel_speed: float = 0.5
    wheel_travel: float = 0.8
    cfl: float = 0.2               # time-step safety factor of every SPH run
    wheel_frames: int = 80         # 11.8 mm of travel per frame at the defaults
    wheel_snapshots: int = 32      # the last 32 frames' particle states, for the angles (θm
    #                                scatters 2–8° per frame: benchmarks/results/frames.md)
    loads: tuple = (5000.0, 7000.0)
    slips: tuple = (0.1, 0.2, 0.3, 0.4)
    heldout: tuple = ((6000.0, 0.08), (5000.0, 0.25), (7000.0, 0.15), (6000.0, 0.35))
    plate_widths: tuple = (0.1, 0.2)
    plate_spacing: float = 0.01
    plate_rate: float = 0.1
    plate_max_sinkage: float = 0.05
    image: bool = True
    quick: bool = False
    batch: bool | None = None      # the wheel sweep as one batched rollout (`sph.wheel_runs`;
    #                                None: on an accelerator only)
    free: str = "a0,a1,b0,kc,kphi,n"   # the joint fit's free parameters (`inverse.fit`)

    def wheel_settings(self, **change) -> dict:
        """The keyword arguments of `sph.wheel_run` / `sph.wheel_runs` for this plan's wheel
        runs (spacing, speed, travel, cfl, frames, snapshots), with `change` applied: the one
        place the benchmarks and tests take them from, so that they share the run cache."""
        kw = dict(spacing=self.wheel_spacing, speed=self.wheel_speed, travel=self.wheel_travel,
                  cfl=self.cfl, frames=self.wheel_frames, snapshots=self.wheel_snapshots)
        kw.update(change)
        return kw


def plan_for(soil: str = "clay-w20", *, quick: bool = False, image: bool = True) -> Plan:
    """The default plan, or the coarse `quick` one (dx 40 mm wheels, 20 mm plates, 0.3 m of
    travel, CFL 0.3, two held-out runs): about 2.5 minutes on 2 cores, for CI."""
    if not quick:
        return Plan(soil=soil, image=image)
    return Plan(soil=soil, wheel_spacing=0.04, wheel_speed=0.5, wheel_travel=0.3, cfl=0.3,
                wheel_frames=20, wheel_snapshots=5, heldout=((6000.0, 0.08), (6000.0, 0.25)),
                plate_spacing=0.02, plate_max_sinkage=0.04, image=image, quick=True)


# ---------------------------------------------------------------------------------------------
# stages


def _table_name(soil_name):
    """The paper's clay (Tables 3/4) behind an SPH soil preset: `clay-w20-lab` and
    `clay-w20-cap` (the same clay with Table 3 as printed, or with an assumed compaction cap)
    are `clay-w20`."""
    return soil_name.removesuffix("-lab").removesuffix("-cap")


def _lab(soil_name):
    """The SPH soil and where its strength comes from: Table 3's c, φ (lab), the paper's
    Abaqus cone from them (eqs. 21–23, Table 2) and the solver's plane-strain cone."""
    from . import presets
    from . import soil as dsoil
    from .sph import SPH_SOILS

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

    from . import sph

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
        sel = (r["sinkage"] > plan.plate_spacing) & (r["pressure"] > 0)
        widths += [b] * int(sel.sum())
        z += list(r["sinkage"][sel])
        p += list(r["pressure"][sel])
    plates = PlateCurves.create(widths, z, p, source="SPH plate tests")
    kc, kphi, n, r2, warnings = plate_regression(plates)
    return plates, {"kc": kc, "kphi": kphi, "n": n, "r2_min": r2, "warnings": warnings,
                    "runs": [{k: r[k] for k in ("plate_width_m", "k_Pa_per_m_n", "n", "r2",
                                                "particles", "steps", "wall_s", "cached")}
                             for r in runs]}


def _image_angles(run):
    """Mean image-path angles [deg] over the accepted snapshots and the count accepted. Soil
    by any colour: on contour renders of the SPH field the loaded soil at the rim is not
    blue, and the paper's blue rule rejects nearly every frame. Exit point by the stress
    colours (`exit_rule="loaded"`), the definition the direct θr uses: the clay behind the
    wheel stays within a fraction of a millimetre of the rim, and the paper's geometric exit
    lands 11° behind the loaded one on these runs (benchmarks/results/vision.md). Rim band
    0.5 px: our renders have exact edges, and the 1.5 px default (for anti-aliased
    screenshots) reads θf / θr 0.3 / 0.1° further from the contact on SPH frames
    (benchmarks/results/frames.md)."""
    from . import vision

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


def _wheel_rows(plan, conditions, cache, bar, image, progress=False):
    from . import sph

    rows = []
    # one batched (vmapped, device-sharded) rollout for the uncached runs of the sweep
    runs = sph.wheel_runs(plan.soil, conditions, **plan.wheel_settings(), cache_dir=cache,
                          batch=plan.batch, progress=progress)
    for (load, slip), run in zip(conditions, runs):
        s = run.summary
        row = {"load_N": load, "slip": slip, **{k: s.get(k, math.nan) for k in (
            "sinkage_m", "drawbar_pull_N", "torque_Nm", "vertical_force_N", "theta_f_deg",
            "theta_m_deg", "theta_r_deg", "steady", "particles", "steps", "wall_s",
            "end_wall_displacement_m")},
            "cached": run.cached}
        if image:
            t0 = time.perf_counter()
            (tf, tm, tr), ok = _image_angles(run)
            row.update(image_theta_f_deg=tf, image_theta_m_deg=tm, image_theta_r_deg=tr,
                       image_frames=ok, image_of=len(run.snapshots),
                       image_s=time.perf_counter() - t0,
                       field_theta_m_deg=_field_theta_m(run))
        rows.append(row)
        bar()
    return rows


def _observations(rows, angles="direct"):
    from inverse import Observations

    from .presets import PAPER_WHEEL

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

    from . import presets
    from .sph import SPH_SOILS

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


def _fits(obs, plates, soil_name, free="a0,a1,b0,kc,kphi,n"):
    import inverse

    out = {}
    lin = inverse.linear_fit(obs, plates)
    fixed, _ = _start(soil_name)
    out["linear"] = {"model": _linear_model(lin, fixed), "params": lin.params,
                     "r2": lin.r2, "warnings": lin.warnings}
    soil0, angles0 = _start(soil_name, lin)
    res = inverse.fit(obs, plates, soil=soil0, angles=angles0, free=free)
    out["joint"] = {"model": (res.soil, res.angles),
                    "params": {k: res.params[k] for k in res.free},
                    "stderr": {k: res.stderr[k] for k in res.free},
                    "converged": bool(res.converged), "cost": float(res.cost),
                    "reduced_chi2": float(res.reduced_chi2), "warnings": res.warnings}
    return out


def _predict(model, rows):
    import diffterra as dt

    from .presets import PAPER_WHEEL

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
    """{parameter set: {quantity: mean over the rows (NaN rows skipped)}}."""
    return {k: {q: float(np.nanmean(v)) for q, v in e.items()} for k, e in errors.items()}


# ---------------------------------------------------------------------------------------------
# pipeline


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


def calibrate(plan: Plan, *, cache_dir: str | None = None, progress: bool = True) -> dict:
    """Run the pipeline; returns a JSON-ready dict (stages, fits, held-out errors, timings)
    plus the `Observations` / `PlateCurves` under the keys "_obs" and "_plates".

    Computes in float64 and, like the rest of the library, leaves JAX's configuration to
    the caller: enable `jax_enable_x64` first (the CLI does); raises RuntimeError otherwise."""
    import jax

    if not jax.config.jax_enable_x64:
        raise RuntimeError("calibrate() computes in float64: call jax.config.update("
                           "'jax_enable_x64', True) before any JAX array is made (the CLI "
                           "python -m diffterra.calibrate does)")
    from inverse._params import canonical

    from . import sph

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
    grid = [(load, slip) for load in plan.loads for slip in plan.slips]
    rows = _wheel_rows(plan, grid, cache, bar, plan.image, progress)
    timing["wheel_tests"] = time.perf_counter() - t
    timing["image_path"] = float(sum(r.get("image_s", 0.0) for r in rows))
    t = time.perf_counter()
    heldout = _wheel_rows(plan, plan.heldout, cache, bar, False, progress)
    timing["heldout_tests"] = time.perf_counter() - t
    # the SPH runs' own wall times (also when this call loaded them from the cache)
    timing["sph_compute_plates"] = float(sum(r["wall_s"] for r in bev["runs"]))
    timing["sph_compute_wheel_grid"] = float(sum(r["wall_s"] for r in rows))
    timing["sph_compute_heldout"] = float(sum(r["wall_s"] for r in heldout))

    t = time.perf_counter()
    obs = {"direct": _observations(rows, "direct")}
    if plan.image:
        obs["image"] = _observations(rows, "image")
    fits = {angles: _fits(o, plates, plan.soil, plan.free) for angles, o in obs.items()}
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

    return {"plan": dataclasses.asdict(plan), "lab": lab, "bevameter": bev, "wheel": rows,
            "heldout": heldout,
            "fits": {a: {m: clean(f) for m, f in by.items()} for a, by in fits.items()},
            "predictions": predictions, "errors": errors,
            "summary": _means(errors), "fit_errors": fit_errors,
            "fit_summary": _means(fit_errors),
            "image_vs_direct": angle_error, "timing_s": timing, "_obs": obs,
            "_plates": plates, "_models": {a: {m: f["model"] for m, f in by.items()}
                                           for a, by in fits.items()}}


# ---------------------------------------------------------------------------------------------
# outputs


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items() if not str(k).startswith("_")}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _fmt(x, digits=3):
    return "n/a" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}g}"


def _plots(result, out_dir):
    """The report's figures (PNG file names); none without matplotlib (the `plot` extra)."""
    from ._optional import available

    if not available("matplotlib"):
        print("figures not written: they need matplotlib (pip install 'diffterra[plot]')",
              file=sys.stderr)
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import diffterra as dt

    from .presets import PAPER_WHEEL

    rows, held = result["wheel"], result["heldout"]
    models = result["_models"]
    slips = np.linspace(0.05, 0.45, 41)
    files = []
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, q, label in zip(axes, ("drawbar_pull_N", "torque_Nm", "sinkage_m"),
                            ("drawbar pull [N]", "torque [N·m]", "sinkage [m]")):
        for load, colour in zip(sorted({r["load_N"] for r in rows + held}), "bgrcmy"):
            sel = [r for r in rows if r["load_N"] == load]
            ax.plot([r["slip"] for r in sel], [r[q] for r in sel], "o", color=colour,
                    label=f"SPH {load:.0f} N (fit)")
            hsel = [r for r in held if r["load_N"] == load]
            ax.plot([r["slip"] for r in hsel], [r[q] for r in hsel], "s", mfc="none",
                    color=colour, label=f"SPH {load:.0f} N (held out)")
            for (name, style) in (("joint", "-"), ("linear", "--")):
                soil, angles = models["direct"][name]
                try:
                    sol = dt.solve(PAPER_WHEEL, soil, angles, load, slips, throw=False)
                    key = {"drawbar_pull_N": "drawbar_pull", "torque_Nm": "torque",
                           "sinkage_m": "sinkage"}[q]
                    y = np.where(np.asarray(sol.converged), np.asarray(getattr(sol, key)), np.nan)
                    ax.plot(slips, y, style, color=colour, lw=1,
                            label=f"{name} fit {load:.0f} N")
                except ValueError:
                    pass
        ax.set_xlabel("slip [-]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    fig.suptitle("Traction–slip: SPH (points) and Bekker–Wong with the fitted parameters "
                 "(lines: joint —, linear – –; direct angles)")
    fig.tight_layout()
    files.append("traction_slip.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, a in zip(axes, "fmr"):
        ax.plot([r["slip"] for r in rows], [r[f"theta_{a}_deg"] for r in rows], "o",
                label="direct")
        if result["plan"]["image"]:
            ax.plot([r["slip"] for r in rows], [r[f"image_theta_{a}_deg"] for r in rows], "x",
                    label="image path")
        ax.set_xlabel("slip [-]")
        ax.set_ylabel(f"θ{a} [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("Contact angles of the SPH runs: direct (rim contact forces) and image path")
    fig.tight_layout()
    files.append("angles.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    keys = list(result["errors"])
    x = np.arange(len(keys))
    for i, (q, label) in enumerate((("drawbar_pull_N", "drawbar pull"), ("torque_Nm", "torque"),
                                    ("sinkage_m", "sinkage"))):
        vals = [100 * np.nanmean(result["errors"][k][q]) for k in keys]
        ax.bar(x + (i - 1) * 0.25, vals, 0.25, label=label)
    ax.set_xticks(x, keys, rotation=15)
    ax.set_ylabel("mean relative error at held-out conditions [%]")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    files.append("errors.png")
    fig.savefig(os.path.join(out_dir, files[-1]), dpi=120)
    plt.close(fig)
    return files


def _report(result, plots):
    plan, bev = result["plan"], result["bevameter"]
    cols = ["a0", "a1", "b0", "kc", "kphi", "n"]
    cols += [k for k in plan["free"].split(",") if k not in cols]
    lines = [f"# Virtual calibration: {plan['soil']}{' (quick)' if plan['quick'] else ''}", "",
             f"Generated by `{_command(plan)}` "
             f"on {time.strftime('%Y-%m-%d')}. SI units; angles in degrees.", "",
             "## 1. Lab parameters → Drucker–Prager", "",
             "Lab (paper Table 3): c = {lab_c_Pa:.4g} Pa, φ = {lab_phi_deg:.3g}°. The SPH soil's "
             "c, φ below are the plane-strain (Lode angle 0) strength of the paper's simulated "
             "Abaqus cone (Table 2, eqs. 21–23), or the lab values for a `-lab` soil "
             "(`diffterra/sph/_material.py`).".format(**result["lab"])
             + (" Compaction cap (assumed, not the paper's soil): p_c0 = {cap_pressure_Pa:.4g} "
                "Pa, λ* = {compression_index:.3g}.".format(**result["lab"])
                if result["lab"].get("cap_pressure_Pa", 0) > 0 else ""), "",
             "| E [Pa] | ν | ρ [kg/m³] | c [Pa] | φ [deg] |", "|---:|---:|---:|---:|---:|",
             "| {E_Pa:.4g} | {poisson:.3g} | {density_kg_m3:.4g} | {c_Pa:.4g} | {phi_deg:.3g} |"
             .format(**result["lab"]), "",
             f"Plane-strain DP (solver, ψ = 0): {result['lab']['plane_strain_dp']}; Abaqus form "
             f"(paper Table 2): {result['lab']['abaqus_dp']}.", "",
             "## 2. Virtual bevameter (SPH strip plates)", "",
             "| plate width [m] | particles | k [Pa/mⁿ] | n | R² (log–log) | wall [s] |",
             "|---:|---:|---:|---:|---:|---:|"]
    for r in bev["runs"]:
        lines.append(f"| {r['plate_width_m']:g} | {r['particles']} | {_fmt(r['k_Pa_per_m_n'])} "
                     f"| {_fmt(r['n'])} | {_fmt(r['r2'])} | {r['wall_s']:.0f} |")
    lines += ["", f"Bekker regression over both widths: kc = {_fmt(bev['kc'])} N/m^(n+1), "
              f"kφ = {_fmt(bev['kphi'])} N/m^(n+2), n = {_fmt(bev['n'])}, "
              f"smallest R² {_fmt(bev['r2_min'])}.", "",
              "## 3. Virtual single-wheel tests", "",
              "| load [N] | slip | sinkage [mm] | drawbar pull [N] | torque [N·m] | Fz [N] | "
              "θf / θm / θr direct | θf / θm / θr image | steady | end wall moved [mm] |",
              "|---:|---:|---:|---:|---:|---:|---|---|---|---:|"]
    for r in result["wheel"] + result["heldout"]:
        img = " / ".join(_fmt(r.get(f"image_theta_{a}_deg"), 3) for a in "fmr") \
            if "image_theta_f_deg" in r else "—"
        held = " (held out)" if r in result["heldout"] else ""
        lines.append(f"| {r['load_N']:.0f}{held} | {r['slip']:g} | {1e3 * r['sinkage_m']:.1f} "
                     f"| {r['drawbar_pull_N']:.0f} | {r['torque_Nm']:.0f} | "
                     f"{r['vertical_force_N']:.0f} | "
                     + " / ".join(_fmt(r[f"theta_{a}_deg"], 3) for a in "fmr")
                     + f" | {img} | {'yes' if r['steady'] else 'no'} | "
                     f"{1e3 * r['end_wall_displacement_m']:.1f} |")
    if result["image_vs_direct"]:
        e = result["image_vs_direct"]
        lines += ["", f"Image path against direct extraction (mean |Δ| over the runs): θf "
                  f"{e['theta_f_deg']:.2f}°, θm {e['theta_m_deg']:.2f}°, θr "
                  f"{e['theta_r_deg']:.2f}°; frames rejected {e['frames_rejected']}/"
                  f"{e['frames']}. θm against its direct counterpart in the field the image "
                  f"shows (centroid of the top 1/12 of the soil's radial stress at the rim): "
                  f"{e['theta_m_deg_vs_field']:.2f}°. A run mean over "
                  f"{result['plan']['wheel_snapshots']} frames; θm and θr scatter 2–8° from "
                  "frame to frame in both paths (benchmarks/results/frames.md: the gaps against "
                  "the number of frames averaged)."]
    lines += ["", "End wall moved: the largest displacement of the soil within r/2 of the bin's "
              "far wall; well below dx (20 mm at the default) means the bow wave did not reach "
              "it.",
              "", "## 4. Inversion", "",
              f"Joint fit: free {', '.join(plan['free'].split(','))}"
              + "".join(f"; fixed {what}" for p, what in (
                  ("c", "c (lab)"), ("phi", "φ (lab)"), ("K", "K (the paper's Table 3)"))
                  if p not in plan["free"].split(",")) + ".", "",
              "| angles | method | " + " | ".join(cols) + " | notes |",
              "|---|---|" + "---:|" * len(cols) + "---|"]
    for angles, by in result["fits"].items():
        for method, f in by.items():
            p = f["params"]
            se = f.get("stderr", {})
            cell = lambda k: _fmt(p.get(k)) + (f" ± {_fmt(se[k], 2)}" if k in se else "")  # noqa
            note = "; ".join(f.get("warnings", []))[:200]
            lines.append(f"| {angles} | {method} | " + " | ".join(cell(k) for k in cols)
                         + f" | {note} |")
    lines += ["", "## 5. Held-out prediction (Bekker–Wong with each parameter set vs fresh SPH "
              "runs)", "", "Mean relative error |model − SPH| / |SPH| over "
              + ", ".join(f"{r['load_N']:.0f} N / s = {r['slip']:g}" for r in result["heldout"])
              + "; in-sample: the same parameter set at the fitted grid (the runs of section 3 "
              "without the held-out ones), the floor the held-out error cannot beat unless "
              "the model form fits the SPH wheel. |ΔDP| / W: the drawbar-pull error over the "
              "load (the error of the pull coefficient DP/W; the relative pull error blows up "
              "where the pull crosses zero):", "",
              "| parameter set | drawbar pull | torque | sinkage | \\|ΔDP\\| / W | in-sample: "
              "drawbar pull | torque | sinkage | \\|ΔDP\\| / W |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    pct = lambda v: "n/a" if not math.isfinite(v) else f"{100 * v:.1f} %"  # noqa: E731
    quantities = ("drawbar_pull_N", "torque_Nm", "sinkage_m", "drawbar_pull_per_load")
    for k, s in result["summary"].items():
        fit = result.get("fit_summary", {}).get(k, {})
        lines.append(f"| {k} | " + " | ".join(pct(s[q]) for q in quantities) + " | "
                     + " | ".join(pct(fit.get(q, math.nan)) for q in quantities) + " |")
    lines += ["", "## Timing [s]", "", "| stage | wall |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in result["timing_s"].items()]
    lines += ["", "(The stage rows are this call's wall time, where cached SPH runs only load; "
              "sph_compute_* are the SPH runs' own wall times, summed; per run in "
              "results.json.)", ""]
    lines += [f"![{p}]({p})" for p in plots]
    return "\n".join(lines) + "\n"


def _command(plan: dict) -> str:
    """The command line that runs `plan` (a `Plan` as a dict)."""
    return (f"python -m diffterra.calibrate --soil {plan['soil']}"
            + (" --quick" if plan["quick"] else "")
            + (f" --wheel-spacing {plan['wheel_spacing']:g}"
               if plan["wheel_spacing"] != plan_for(plan["soil"], quick=plan["quick"]).wheel_spacing
               else "")
            + (f" --free {plan['free']}" if plan["free"] != Plan.free else ""))


def write_outputs(result, out_dir):
    """report.md, results.json, observations_{direct,image}.csv, heldout.csv, plates.csv, PNGs."""
    import inverse

    os.makedirs(out_dir, exist_ok=True)
    for angles, obs in result["_obs"].items():
        inverse.write_observations(os.path.join(out_dir, f"observations_{angles}.csv"), obs)
    inverse.write_plates(os.path.join(out_dir, "plates.csv"), result["_plates"])
    held = _observations(result["heldout"], "direct")
    inverse.write_observations(os.path.join(out_dir, "heldout.csv"), held)
    plots = _plots(result, out_dir)
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(_jsonable(result), f, indent=1)
    with open(os.path.join(out_dir, "report.md"), "w") as f:
        f.write(_report(result, plots))


def write_default_dataset(result, out_dir):
    """The embedded default dataset of `python -m diffterra.invert` from a calibration:
    `default_observations.csv` (the wheel grid, direct angles), `default_plates.csv` (the SPH
    plate points the bevameter regression used), `default_heldout.csv` and
    `default_dataset.json` (provenance, the joint fit's start and fixed values, the free
    parameters; no truth: these are virtual measurements)."""
    import inverse
    from inverse._params import as_dict

    from .sph import SOLVER_VERSION

    plan = result["plan"]
    os.makedirs(out_dir, exist_ok=True)
    inverse.write_observations(os.path.join(out_dir, "default_observations.csv"),
                               result["_obs"]["direct"])
    inverse.write_plates(os.path.join(out_dir, "default_plates.csv"), result["_plates"])
    inverse.write_observations(os.path.join(out_dir, "default_heldout.csv"),
                               _observations(result["heldout"], "direct"))
    start = as_dict(*_start(plan["soil"], None))
    wheel = f"{len(result['wheel'])} runs: loads {', '.join(f'{w:g}' for w in plan['loads'])} N"
    command = _command(plan) + " --export-default diffterra/data"
    meta = {
        "provenance": (
            f"SPH virtual tests (diffterra.sph, solver version {SOLVER_VERSION}, "
            f"{time.strftime('%Y-%m-%d')}): soil {plan['soil']} (the paper's simulated 20 % "
            "clay, see diffterra/sph/_material.py), 2D plane strain, rigid paper wheel "
            f"r = 0.4154 m, b = 0.285 m, {wheel} × slips "
            f"{', '.join(f'{s:g}' for s in plan['slips'])}, dx = {plan['wheel_spacing']:g} m, "
            f"{plan['wheel_travel']:g} m of travel in {plan['wheel_frames']} frames; steady "
            "means of sinkage, drawbar pull, torque, and the rim-contact-force angles (2 % "
            f"threshold) averaged over the last {plan['wheel_snapshots']} frames; strip plates at "
            f"{', '.join(f'{b:g}' for b in plan['plate_widths'])} m, dx = "
            f"{plan['plate_spacing']:g} m. Virtual, not measured; no known truth. "
            f"Regenerate with `{command}`."),
        "command": command,
        "solver_version": SOLVER_VERSION,
        "start": start,
        "free": plan["free"].split(","),
    }
    with open(os.path.join(out_dir, "default_dataset.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")


def main(argv=None) -> int:
    from ._compilation_cache import enable_compilation_cache
    from .sph import SPH_SOILS

    enable_compilation_cache()

    ap = argparse.ArgumentParser(prog="python -m diffterra.calibrate",
                                 description=__doc__.splitlines()[0])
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
    ap.add_argument("--export-default", metavar="DIR",
                    help="also write the invert CLI's embedded default dataset (default_*.csv, "
                         "default_dataset.json) to DIR (diffterra/data to replace it)")
    args = ap.parse_args(argv)
    from inverse._params import canonical

    try:
        free = ",".join(canonical(args.free))
    except ValueError as err:
        ap.error(f"--free: {err}")
    if args.wheel_spacing is not None and not 0.002 <= args.wheel_spacing <= 0.1:
        ap.error(f"--wheel-spacing: {args.wheel_spacing} m is outside 0.002–0.1 m")
    plan = dataclasses.replace(plan_for(args.soil, quick=args.quick, image=not args.no_image),
                               batch={"auto": None, "always": True, "never": False}[args.batch],
                               free=free)
    if args.wheel_spacing is not None:
        plan = dataclasses.replace(plan, wheel_spacing=args.wheel_spacing)
    import jax

    jax.config.update("jax_enable_x64", True)   # the CLI computes in float64
    t0 = time.perf_counter()
    result = calibrate(plan, cache_dir=args.cache, progress=not args.quiet)
    write_outputs(result, args.out)
    if args.export_default:
        write_default_dataset(result, args.export_default)
        print(f"wrote the default dataset to {args.export_default}")
    print(f"wrote {os.path.join(args.out, 'report.md')} ({time.perf_counter() - t0:.0f} s)")
    for where, key in (("held-out", "summary"), ("in-sample", "fit_summary")):
        for k, v in result[key].items():
            print(f"  {where} mean relative error, {k:16s}: drawbar pull "
                  f"{100 * v['drawbar_pull_N']:.1f} %, torque {100 * v['torque_Nm']:.1f} %, "
                  f"sinkage {100 * v['sinkage_m']:.1f} % (|ΔDP|/W "
                  f"{100 * v['drawbar_pull_per_load']:.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
