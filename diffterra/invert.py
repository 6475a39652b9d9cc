"""`python -m diffterra.invert`: fit Bekker–Wong soil and contact-angle parameters to data.

Joint least-squares fit (the default, `--method both` also runs the paper's linear fit for
comparison) of a0, a1, b0 (Wong–Reece contact angles, eqs. 6–7) and kc, kphi, n (pressure–
sinkage, eq. 1) to single-wheel observations and optional plate curves.

Units. Observations CSV (`--data`), one row per steady-state operating point:
  load_N [N], slip [-] in (-1, 1] (required); any of sinkage_m [m], drawbar_pull_N [N],
  torque_Nm [N·m], theta_f_deg, theta_m_deg, theta_r_deg [degrees] (empty cell = not
  observed); optional wheel_radius_m, wheel_width_m [m], group (a label).
Plates CSV (`--plates`): plate_width_m [m] (b of eq. 1: a strip plate's width, a circular
  plate's radius), sinkage_m [m], pressure_Pa [Pa].
Results are in SI: kc [N/m^(n+1)], kphi [N/m^(n+2)], n [-], c [Pa], phi [rad], K [m].

With no arguments it runs on the embedded default dataset: VIRTUAL single-wheel and plate
tests of the paper's 20 % clay by diffterra's SPH rig (`python -m diffterra.calibrate`; its
provenance in diffterra/data/default_dataset.json). A known-truth synthetic dataset made by the
forward model is next to it (diffterra/data/synthetic_*; `--data`, `--plates`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import sys
import time
from importlib import resources

from ._errors import DiffterraError

_EXIT_INPUT = 2


class InputError(DiffterraError):
    """Bad command-line input; printed as one line, exit status 2."""


def _parser():
    p = argparse.ArgumentParser(prog="python -m diffterra.invert", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", metavar="obs.csv", help="single-wheel observations (see Units)")
    p.add_argument("--plates", metavar="plates.csv",
                   help="plate pressure–sinkage curves (see Units)")
    p.add_argument("--wheel-radius", type=float, metavar="M",
                   help="wheel radius [m] for rows without a wheel_radius_m column")
    p.add_argument("--wheel-width", type=float, metavar="M",
                   help="wheel width b [m] for rows without a wheel_width_m column")
    p.add_argument("--group", help="use only the rows with this group label")
    p.add_argument("--free", default="a0,a1,b0,kc,kphi,n",
                   help="free parameters, comma separated, from a0,a1,b0,b1,kc,kphi,n,c,phi,K "
                        "(default: %(default)s); the others stay at --init")
    p.add_argument("--init", metavar="PRESET|JSON",
                   help="start and fixed values: a soil preset name (clay-w15, clay-w20, "
                        "lete-sand, dry-sand, clayey-soil-thailand), or JSON (inline or a "
                        "file) with parameters in SI, e.g. '{\"c\": 4100, \"phi_deg\": 17.5}' "
                        "over clay-w20. Default: the embedded dataset's stated start, or "
                        "clay-w20 with a0=0.4, a1=0.3, b0=0, b1=0")
    p.add_argument("--method", choices=("joint", "linear", "both"), default="both",
                   help="joint least squares, the paper's linear fit (eqs. 29–30 + plate "
                        "regression), or both (default)")
    p.add_argument("--solver", choices=("lm", "jaxopt-lm", "lbfgs", "adam"), default="lm",
                   help="joint-fit solver: Levenberg–Marquardt (default; jaxopt-lm: jaxopt's, "
                        "compiled as one loop) or optax's lbfgs / adam")
    p.add_argument("--loss", choices=("linear", "soft_l1", "huber", "cauchy"), default="linear",
                   help="robust loss for outliers (default: plain least squares)")
    p.add_argument("--f-scale", type=float, default=3.0,
                   help="robust-loss threshold in residual-scale units (default 3)")
    p.add_argument("--scales", metavar="JSON",
                   help="residual scales, the uncertainty of one observation, as JSON (inline "
                        "or a file) keyed by column: sinkage_m, drawbar_pull_N, torque_Nm, "
                        "theta_f_deg, theta_m_deg, theta_r_deg, pressure_Pa; a number in the "
                        "column's unit or a percentage, e.g. '{\"drawbar_pull_N\": 15, "
                        "\"theta_m_deg\": 1.5}'. Default: the embedded dataset's stated "
                        "scales, else 1 %% of each value (floored at 5 %% of the largest) and "
                        "0.5 deg")
    p.add_argument("--out", metavar="DIR",
                   help="write results.json, fit.png and residuals.csv to DIR")
    p.add_argument("--json", action="store_true",
                   help="print the result as JSON on stdout and nothing else")
    return p


# ---------------------------------------------------------------------------------------------
# inputs


def _default_dataset():
    base = resources.files("diffterra") / "data"
    meta = json.loads((base / "default_dataset.json").read_text())
    return (str(base / "default_observations.csv"), str(base / "default_plates.csv"), meta)


def _json_option(flag, text, missing):
    """The JSON value of option `flag`: `text` itself when it starts with { or [, else the
    file it names (`missing`: the error when there is no such file)."""
    raw = text.strip()
    if not raw.startswith(("{", "[")):
        if not os.path.exists(raw):
            raise InputError(missing)
        try:
            with open(raw) as f:
                raw = f.read()
        except OSError as err:
            raise InputError(f"{text}: cannot read file: {err.strerror}") from None
    try:
        return json.loads(raw)
    except json.JSONDecodeError as err:
        raise InputError(f"{flag}: invalid JSON at line {err.lineno} column {err.colno}: "
                         f"{err.msg}") from None


def _scales(text, dataset):
    """The residual scales keyed by column (`inverse.SCALE_COLUMNS`; numbers in the column's
    unit or percentages): the defaults, over them the embedded dataset's stated scales, over
    those `--scales` (JSON inline or a file)."""
    import inverse as inv

    out = {inv.SCALE_COLUMNS[q]: (v if isinstance(v, str) else
                                  math.degrees(v) if q.startswith("theta") else v)
           for q, v in inv.DEFAULT_SCALES.items()}
    if dataset is not None:
        out.update(dataset.get("scales", {}))
    if text is None:
        return out
    given = _json_option("--scales", text, f"--scales {text!r}: neither JSON nor an existing "
                                           "file")
    if not isinstance(given, dict):
        raise InputError("--scales: expected a JSON object such as '{\"drawbar_pull_N\": 15}'")
    try:
        inv.scales_from_columns(given)
    except ValueError as err:
        raise InputError(f"--scales: {err}") from None
    out.update(given)
    return out


def _start_values(init, default):
    """Start/fixed parameter values (SI) from --init."""
    from inverse._params import PARAMETERS, as_dict

    from . import ContactAngles, presets

    if init is None:
        return dict(default), None
    text = init.strip()
    if text in presets.SOILS:
        angles = (presets.paper_angles(text, 5000.0) if ("clay" in text and "thailand" not in text)
                  else ContactAngles())
        return as_dict(presets.soil(text), angles), text
    given = _json_option("--init", text, f"--init {init!r}: not a preset name "
                                         f"({', '.join(presets.SOILS)}), JSON, or an existing "
                                         "JSON file")
    if not isinstance(given, dict):
        raise InputError("--init: JSON must be an object of parameter values")
    base = given.pop("preset", "clay-w20")
    values, _ = _start_values(base, default)
    for key, v in given.items():
        name = key[:-4] if key.endswith("_deg") else key
        if name not in PARAMETERS:
            raise InputError(f"--init: unknown parameter {key!r}; known: {', '.join(PARAMETERS)}"
                             " (phi also as phi_deg)")
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"--init: {key} must be a finite number, got {v!r}")
        values[name] = math.radians(v) if key.endswith("_deg") else float(v)
    return values, "JSON"


def _load(args):
    import inverse as inv

    dataset = None
    if args.data is None:
        obs_path, plates_path, meta = _default_dataset()
        dataset = meta
        if args.plates is not None:
            plates_path = args.plates
    else:
        obs_path, plates_path = args.data, args.plates
    for flag in ("wheel_radius", "wheel_width"):
        v = getattr(args, flag)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise InputError(f"--{flag.replace('_', '-')} must be a positive length in m, "
                             f"got {v}")
    obs = inv.read_observations(obs_path, wheel_radius=args.wheel_radius,
                                wheel_width=args.wheel_width)
    if args.group is not None:
        sel = obs.group == args.group
        if not sel.any():
            raise InputError(f"{obs_path}: no rows with group {args.group!r} (groups: "
                             f"{', '.join(sorted(set(obs.group)))})")
        obs = obs.subset(sel)
    plates = inv.read_plates(plates_path) if plates_path else None
    return obs, plates, dataset, obs_path


# ---------------------------------------------------------------------------------------------
# output


def _fmt(x, digits=5):
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}"


def _print_table(obs, plates, joint, linear, values0, truth, free, timings):
    from inverse._data import UNITS as UNITS_SI
    from inverse._params import PARAMETERS, UNITS

    names = [p for p in PARAMETERS if p in free or (linear is not None and p in (
        "a0", "a1", "b0", "kc", "kphi", "n"))]
    cols = ["parameter", "unit", "start"]
    if joint is not None:
        cols += ["joint fit", "± std.err"]
    if truth:
        cols += ["truth"]
    if joint is not None and truth:
        cols += ["(fit−truth)/σ"]
    if linear is not None:
        cols += ["linear fit"]
    rows = []
    for p in names:
        row = [p, UNITS[p], _fmt(values0[p])]
        if joint is not None:
            row += [_fmt(joint.params[p], 7), _fmt(joint.stderr.get(p, math.nan), 3)
                    if p in free else "fixed"]
        if truth:
            row += [_fmt(truth[p], 7)]
        if joint is not None and truth:
            se = joint.stderr.get(p, math.nan)
            dev = (joint.params[p] - truth[p]) / se if p in free and se and se > 0 else math.nan
            row += [f"{dev:+.2f}" if math.isfinite(dev) else "—"]
        if linear is not None:
            row += [_fmt(linear.params.get(p, math.nan), 7)]
        rows.append(row)
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(x.ljust(w) for x, w in zip(r, widths)))
    print()
    if joint is not None:
        for name, comb in joint.combinations.items():
            print(f"identifiable combination: {name} = {_fmt(comb['value'], 7)} ± "
                  f"{_fmt(comb['stderr'], 3)} {comb['unit']}")
        print(f"joint fit: {joint.solver} solver, {joint.iterations} iterations, "
              f"{'converged' if joint.converged else 'NOT converged'}, "
              f"{timings['joint']:.2f} s (including compilation)")
        print(f"  cost ½Σr² = {joint.cost:.4g}, dof = {joint.dof}, reduced χ² = "
              f"{joint.reduced_chi2:.3g}, Jacobian condition number = "
              f"{joint.condition_number:.3g}, rank {joint.rank}/{len(joint.free)}")
        print("  RMS residual per quantity, in scale units and in SI (observed − fitted):")
        for q, r in joint.residuals.items():
            ok = [i for i, x in enumerate(r) if math.isfinite(float(x))]
            if not ok:
                continue
            rms = math.sqrt(sum(float(r[i]) ** 2 for i in ok) / len(ok))
            observed = plates.pressure if q == "pressure" else getattr(obs, q)
            conv, unit = ((math.degrees, "deg") if q.startswith("theta") else
                          (float, UNITS_SI[q]))
            rms_si = math.sqrt(sum((conv(float(observed[i])) - conv(float(
                joint.predictions[q][i]))) ** 2 for i in ok) / len(ok))
            print(f"    {q:13s} {rms:7.3f}   {rms_si:10.4g} {unit:4s} ({len(ok)} values)")
    if linear is not None:
        print(f"linear fit (paper eqs. 29–30): R² of θm/θf vs slip = "
              f"{_fmt(linear.r2.get('theta_m_ratio'), 4)}, θr/θf scatter = "
              f"{_fmt(linear.b0_std, 3)}" + (
                  f", plate log–log R² ≥ {_fmt(linear.r2['plates'], 5)}"
                  if "plates" in linear.r2 else ""))
    warnings = (joint.warnings if joint is not None else []) + (
        linear.warnings if linear is not None else [])
    if warnings:
        print("\nwarnings:")
        for w in warnings:
            print(f"  - {w}")


def _residual_rows(obs, joint):
    from inverse._data import OBS_COLUMNS, QUANTITIES

    header = ["line", "group", "load_N", "slip"]
    for q in QUANTITIES:
        col = OBS_COLUMNS[q]
        header += [f"{col}_observed", f"{col}_fitted", f"{q}_scaled_residual"]
    rows = []
    for i in range(len(obs)):
        row = [int(obs.line[i]), obs.group[i], obs.load[i], obs.slip[i]]
        for q in QUANTITIES:
            conv = math.degrees if q.startswith("theta") else float
            o, f = float(getattr(obs, q)[i]), float(joint.predictions[q][i])
            r = float(joint.residuals[q][i])
            row += ["" if not math.isfinite(o) else f"{conv(o):.8g}", f"{conv(f):.8g}",
                    "" if not math.isfinite(r) else f"{r:.5g}"]
        rows.append(row)
    return header, rows


@contextlib.contextmanager
def _atomic(path, mode="w"):
    tmp = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.tmp")
    try:
        with open(tmp, mode, **({"newline": ""} if "b" not in mode else {})) as f:
            yield f
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _write_outputs(out_dir, result_json, obs, plates, joint, models):
    os.makedirs(out_dir, exist_ok=True)
    with _atomic(os.path.join(out_dir, "results.json")) as f:
        json.dump(result_json, f, indent=1)
        f.write("\n")
    if joint is not None:
        header, rows = _residual_rows(obs, joint)
        with _atomic(os.path.join(out_dir, "residuals.csv")) as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
    from ._optional import available

    if not available("matplotlib"):
        print("fit.png not written: figures need matplotlib (pip install 'diffterra[plot]')",
              file=sys.stderr)
        return
    import matplotlib

    matplotlib.use("Agg")
    from inverse._plot import plot_fit

    fig = plot_fit(obs, plates, models, title="diffterra inversion: observed (markers) and "
                   "fitted (lines)")
    with _atomic(os.path.join(out_dir, "fit.png"), "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)


# ---------------------------------------------------------------------------------------------


def _run(args):
    import jax

    jax.config.update("jax_enable_x64", True)  # the CLI computes in float64
    import inverse as inv
    from inverse._params import as_pytrees, canonical

    obs, plates, dataset, obs_path = _load(args)
    try:
        free = canonical(args.free)
    except ValueError as err:
        raise InputError(f"--free: {err}") from None
    if dataset is not None:
        default_start = {**dataset.get("truth", {}), **dataset["start"]}
    else:
        from inverse._params import as_dict

        from . import ContactAngles, presets

        default_start = as_dict(presets.CLAY_W20, ContactAngles(0.4, 0.3, 0.0, 0.0))
    values0, init_source = _start_values(args.init, default_start)
    truth = dataset.get("truth") if dataset is not None and args.plates is None else None
    n_obs = obs.count() + (len(plates) if plates is not None else 0)
    if args.method != "linear" and n_obs < len(free):
        raise InputError(f"{obs_path}: {n_obs} observed values cannot determine {len(free)} "
                         f"free parameters ({', '.join(free)})")
    soil0, angles0 = as_pytrees(values0)
    scales = _scales(args.scales, dataset)
    quiet = args.json
    if not quiet:
        if dataset is not None:
            print("diffterra inversion on the EMBEDDED DEFAULT DATASET — virtual (SPH), not "
                  "measured:\n  " + dataset["provenance"] + "\n")
        print(f"data: {len(obs)} wheel rows ({obs.count()} observed values) from {obs_path}"
              + (f"; {len(plates)} plate points at widths "
                 f"{', '.join(f'{b:g}' for b in plates.widths())} m" if plates else
                 "; no plate curves"))
        fixed = [p for p in values0 if p not in free]
        print(f"free: {', '.join(free)}; fixed: " + ", ".join(
            f"{p} = {values0[p]:.6g}" for p in fixed))
        print("residual scales: " + ", ".join(f"{k} {v:.4g}" if not isinstance(v, str)
                                              else f"{k} {v}" for k, v in scales.items())
              + (" (the dataset's)" if dataset is not None and args.scales is None
                 and dataset.get("scales") else "") + "\n")
    timings = {}
    joint = linear = None
    extra_warnings = []
    if dataset is None and init_source is None and any(p not in free for p in ("c", "phi", "K")):
        extra_warnings.append("c, phi, K are fixed at the clay-w20 preset values; pass your "
                              "shear-test values with --init")
    if args.method in ("joint", "both"):
        if not quiet:
            print("joint fit: compiling the model and its Jacobian (first call, ~10–20 s)...",
                  file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            joint = inv.fit(obs, plates, free=free, soil=soil0, angles=angles0, loss=args.loss,
                            f_scale=args.f_scale, solver=args.solver,
                            scales=inv.scales_from_columns(scales))
        except ValueError as err:
            raise InputError(f"{obs_path}: {err}") from None
        timings["joint"] = time.perf_counter() - t0
        joint.warnings[:0] = extra_warnings
    if args.method in ("linear", "both"):
        linear = inv.linear_fit(obs, plates, by_group=len(set(obs.group)) > 1)

    result = joint.to_json() if joint is not None else {
        "params": {}, "stderr": {}, "correlation": None, "cost": None, "converged": True,
        "warnings": list(extra_warnings)}
    if linear is not None:
        lin = linear.to_json()
        if joint is None:
            result["params"] = lin["params"]
            result["warnings"] += lin["warnings"]
            result["r2"] = lin["r2"]
        result["linear"] = lin
    result["method"] = args.method
    result["scales"] = scales
    result["start"] = values0
    if truth is not None:
        result["truth"] = truth
    if dataset is not None:
        result["dataset"] = dataset["provenance"]

    models = {}
    if joint is not None:
        models["joint fit"] = (joint.soil, joint.angles)
    if linear is not None:
        lin_values = dict(values0)
        lin_values.update({k: v for k, v in linear.params.items() if math.isfinite(v)})
        models["linear fit (paper)"] = as_pytrees(lin_values)
    if args.out:
        _write_outputs(args.out, result, obs, plates, joint, models)
    if args.json:
        json.dump(result, sys.stdout, indent=1)
        print()
        return 0
    _print_table(obs, plates, joint, linear, values0, truth, free, timings)
    if args.out:
        print(f"\nwrote {os.path.join(args.out, 'results.json')}, fit.png"
              + (", residuals.csv" if joint is not None else ""))
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from inverse import DataError

    from ._compilation_cache import enable_compilation_cache

    enable_compilation_cache()

    try:
        return _run(args)
    except (InputError, DataError) as err:
        print(f"python -m diffterra.invert: error: {err}", file=sys.stderr)
        return _EXIT_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
