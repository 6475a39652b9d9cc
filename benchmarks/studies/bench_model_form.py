"""Which physics the paper's Bekker–Wong form misses against the 3D SPH wheel: the joint
least-squares fit of the paper's form and of one-term variants (slip-sinkage, the rim's
shear law) to the committed 3D run summaries, residuals over the runs' own standard errors.

The variants (each one parameter more, zero for the paper's form):

- `exponent`: the sinkage exponent growing with slip, n(s) = n + n1 s (the slip-sinkage form
  of Ding et al. 2011, J. Terramechanics 48);
- `modulus`: the pressure–sinkage moduli softening with slip, (kc, kφ) e^(−m s);
- `front rise`: the soil pushed up the wheel's front meets the rim h above the undisturbed
  surface (the 3D runs read 29–33 mm: `wheel3d_grid.md`'s entry-geometry table), so the rim
  stresses are those of a wheel sunk z + h (θf = arccos(1 − (z + h)/r), eqs. 5, 9) while the
  wheel's bottom sits z below the surface: the model solved as the paper's, its sinkage
  reported less h;
- and, not a new term, the paper's form with the shear deformation modulus K free (fixed
  elsewhere at the paper's Table 3 value: no lab test of the SPH soil gives it);
- the rim's interface as the shear law: the SPH wheel shears the soil through Coulomb
  friction 0.4 without adhesion (`sph.Config.friction`), weaker than the soil (c + σ tan φ >
  0.4 σ below σ = c/(0.4 − tan φ) ≈ 160 kPa), so eq. 3 with c = 0 and tan φ = 0.4, with K
  at the paper's value and free;
- the rim's interface mobilised with slip: eq. 3 with c = 0 and tan φ = 0.4 (1 − e^(−s/s0)),
  s0 free: the share of the rim's Coulomb limit the 3D runs mobilise grows with slip, not
  with the shear displacement j (median τ/(0.4 σ) 0.67/0.81/0.93/0.98 at s = 0.1–0.4,
  `rim_shear.md`), and the SPH torque grows by the same 1.45× from s = 0.1 to 0.4.

`--plate-scale F`: the plates' residual scale as a fraction of the pressure (default 0.01);
a large one (1e3) leaves kc, kφ, n to the wheel rows alone: whether the plane-strain strip
plates (the calibration's virtual bevameter) are what keeps the form off the 3D wheel's
sinkage. `--angle-factor F` multiplies the angles' scales (1: the runs' standard errors).

Free: a0, a1, b0, kc, kφ, n (and the variant's term); fixed: c, φ of the SPH soil (lab) and the
paper's K (Table 3), b1 = 0, as `diffterra.calibrate`'s joint fit. Data: the grid's sinkage,
drawbar pull, torque and θf, θm, θr (direct), each over the root mean square of the runs'
standard errors (`calibrate.measured_scales`), and the virtual plates (`--plates`, a
calibration's `plates.csv`, or the plan's plate runs from `--cache`) over 1 %. SciPy's
bounded `trf` on the model's exact JAX Jacobian. Held-out rows (`--heldout`) are predicted,
not fitted.

    python benchmarks/studies/bench_model_form.py
        [--grid benchmarks/results/wheel3d_grid.csv]
        [--heldout benchmarks/results/wheel3d_heldout.csv]
        [--plates diffterra/data/default_plates.csv] [--cache DIR]
        [--out benchmarks/results/model_form.md]
"""

from __future__ import annotations

import argparse
import enum
import math
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from _report import RESULTS, commit_of, write_report  # noqa: E402

jax.config.update("jax_enable_x64", True)

import diffterra as dt  # noqa: E402
from diffterra import presets  # noqa: E402
from diffterra.calibrate import _summaries, measured_scales, plan_for  # noqa: E402
from diffterra.presets import PAPER_WHEEL  # noqa: E402


class Variant(enum.Enum):
    PAPER = "paper form"
    EXPONENT = "n(s) = n + n1 s"
    MODULUS = "(kc, kφ) e^(−m s)"
    FRONT_RISE = "front rise h"
    SHEAR_K = "paper form, K free"
    INTERFACE = "rim friction as the shear law (c = 0, tan φ = 0.4)"
    INTERFACE_K = "rim friction as the shear law, K free"
    INTERFACE_SLIP = "rim friction mobilised with slip, 0.4 (1 − e^(−s/s0))"


NAMES = ("a0", "a1", "b0", "kc", "kphi", "n", "extra")
QUANTITIES = ("sinkage_m", "drawbar_pull_N", "torque_Nm", "theta_f_deg", "theta_m_deg",
              "theta_r_deg")
LOWER = np.array([0.0, 0.0, -0.9, -np.inf, -np.inf, 1e-3, -5.0])
UPPER = np.array([1.0, 1.0, 0.9, np.inf, np.inf, 2.0, 5.0])
#: the SPH wheel's rim–soil Coulomb friction (`sph.Config.friction`, the paper's 0.4)
RIM_FRICTION = 0.4
X_SCALE = np.array([0.1, 0.1, 0.1, 1e3, 1e4, 0.05, 0.01])


def predict(p, load, slip, variant: Variant, soil0):
    """(6, N) sinkage [m], pull [N], torque [N·m], θf, θm, θr [rad] of the variant."""
    a0, a1, b0, kc, kphi, n, extra = p
    if variant is Variant.EXPONENT:
        soil = dt.Soil(kc=kc, kphi=kphi, n=n + extra * slip, c=soil0.c, phi=soil0.phi,
                       K=soil0.K)
    elif variant is Variant.MODULUS:
        g = jnp.exp(-extra * slip)
        soil = dt.Soil(kc=kc * g, kphi=kphi * g, n=n, c=soil0.c, phi=soil0.phi, K=soil0.K)
    elif variant is Variant.INTERFACE_SLIP:
        mobilised = RIM_FRICTION * (1.0 - jnp.exp(-slip / extra))
        soil = dt.Soil(kc=kc, kphi=kphi, n=n, c=0.0, phi=jnp.arctan(mobilised), K=soil0.K)
    elif variant in (Variant.INTERFACE, Variant.INTERFACE_K):
        soil = dt.Soil(kc=kc, kphi=kphi, n=n, c=0.0, phi=math.atan(RIM_FRICTION),
                       K=extra if variant is Variant.INTERFACE_K else soil0.K)
    else:
        soil = dt.Soil(kc=kc, kphi=kphi, n=n, c=soil0.c, phi=soil0.phi,
                       K=extra if variant is Variant.SHEAR_K else soil0.K)
    angles = dt.ContactAngles(a0=a0, a1=a1, b0=b0, b1=0.0)
    sol = dt.solve(PAPER_WHEEL, soil, angles, load, slip, throw=False)
    sinkage = sol.sinkage - (extra if variant is Variant.FRONT_RISE else 0.0)
    return jnp.stack([sinkage, sol.drawbar_pull, sol.torque, sol.theta_f, sol.theta_m,
                      sol.theta_r])


def _observed(rows):
    out = np.array([[float(r[q]) for r in rows] for q in QUANTITIES])
    out[3:] = np.radians(out[3:])
    return out


def fit(variant, rows, plates, scales, soil0, start, plate_scale=0.01):
    """The variant's least-squares fit to `rows` and `plates` over `scales` (the plates over
    `plate_scale` of their pressure)."""
    load = jnp.asarray([float(r["load_N"]) for r in rows])
    slip = jnp.asarray([float(r["slip"]) for r in rows])
    obs = _observed(rows)
    scale = np.array([math.radians(scales[q]) if q.endswith("_deg") else scales[q]
                      for q in QUANTITIES])[:, None]
    pw, pz, pp = (jnp.asarray(plates[k]) for k in ("width", "sinkage", "pressure"))

    def residuals(p):
        wheel = (predict(p, load, slip, variant, soil0) - obs) / scale
        plate = ((p[3] / pw + p[4]) * jnp.exp(p[5] * jnp.log(pz)) - pp) / (plate_scale * pp)
        return jnp.concatenate([wheel.reshape(-1), plate])

    free = [0, 1, 2, 3, 4, 5] + ([6] if variant not in (Variant.PAPER, Variant.INTERFACE)
                                 else [])
    lower, upper = LOWER.copy(), UPPER.copy()
    if variant is Variant.FRONT_RISE:
        lower[6], upper[6] = 0.0, 0.15       # [m]
    x0 = np.array(start, float)
    if variant in (Variant.SHEAR_K, Variant.INTERFACE_K):
        lower[6], upper[6], x0[6] = 1e-4, 0.2, soil0.K   # [m]
    if variant is Variant.INTERFACE_SLIP:
        lower[6], upper[6], x0[6] = 1e-3, 2.0, 0.1       # s0 [-]
    r_fn, j_fn = jax.jit(residuals), jax.jit(jax.jacfwd(residuals))

    def full(q):
        p = x0.copy()
        p[free] = q
        return jnp.asarray(p)

    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    res = least_squares(lambda q: np.asarray(r_fn(full(q))),
                        x0[free], jac=lambda q: np.asarray(j_fn(full(q)))[:, free],
                        bounds=(lower[free], upper[free]), x_scale=X_SCALE[free],
                        max_nfev=500)
    p = np.asarray(full(res.x))
    wheel_r = res.fun[:obs.size].reshape(obs.shape)
    return {"params": p, "free": free, "chi2": float(res.fun @ res.fun),
            "dof": len(res.fun) - len(free), "status": int(res.status),
            "rms": np.sqrt((wheel_r**2).mean(axis=1)),
            "plate_rms": float(np.sqrt((res.fun[obs.size:]**2).mean())),
            "on_bound": [NAMES[i] for i, v in zip(free, res.x)
                         if min(v - lower[i], upper[i] - v) < 1e-6 * max(1.0, abs(v))],
            "wall_s": time.perf_counter() - t0}


def errors(p, rows, variant, soil0):
    """Mean relative error of sinkage, pull, torque and mean |ΔDP|/W over `rows` [-]."""
    load = jnp.asarray([float(r["load_N"]) for r in rows])
    slip = jnp.asarray([float(r["slip"]) for r in rows])
    # under jit: the eager input checks refuse a fit that put θr on θm at one slip
    pred = np.asarray(jax.jit(lambda q: predict(q, load, slip, variant, soil0))(jnp.asarray(p)))
    obs = _observed(rows)
    rel = np.abs(pred[:3] - obs[:3]) / np.abs(obs[:3])
    return rel.mean(axis=1), float(np.mean(np.abs(pred[1] - obs[1]) / np.asarray(load))), pred


def _plates(args, plan):
    if args.plates:
        import inverse

        pc = inverse.read_plates(args.plates)
        return {"width": pc.width, "sinkage": pc.sinkage, "pressure": pc.pressure}, args.plates
    from diffterra import sph
    from diffterra.calibrate._pipeline import _bevameter

    plates, _ = _bevameter(plan, args.cache or sph.default_cache_dir(), lambda *a: None)
    return ({"width": plates.width, "sinkage": plates.sinkage, "pressure": plates.pressure},
            "the plan's SPH plate runs")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default=os.path.join(RESULTS, "wheel3d_grid.csv"))
    ap.add_argument("--heldout", default=os.path.join(RESULTS, "wheel3d_heldout.csv"))
    ap.add_argument("--plates", help="plate points CSV (a calibration's plates.csv)")
    ap.add_argument("--cache", help="SPH run cache for the plate runs (without --plates)")
    ap.add_argument("--soil", default="clay-w20")
    ap.add_argument("--plate-scale", type=float, default=0.01,
                    help="the plates' residual scale, a fraction of the pressure")
    ap.add_argument("--angle-factor", type=float, default=1.0,
                    help="multiplies the angles' residual scales")
    ap.add_argument("--out", default=os.path.join(RESULTS, "model_form.md"))
    args = ap.parse_args(argv)
    plan = plan_for(args.soil, dim=3)
    settings = _summaries.plan_settings(plan)
    grid = list(_summaries.matching(_summaries.read_summaries(args.grid), settings).values())
    held = (list(_summaries.matching(_summaries.read_summaries(args.heldout),
                                     settings).values())
            if os.path.exists(args.heldout) else [])
    if not grid:
        sys.exit(f"{args.grid}: no rows with the 3D plan's settings")
    scales = measured_scales(grid)
    if scales is None:
        sys.exit(f"{args.grid}: rows without standard errors (*_se_* columns)")
    if args.plate_scale <= 0 or args.angle_factor <= 0:
        sys.exit("--plate-scale and --angle-factor must be positive")
    scales = {q: v * (args.angle_factor if q.endswith("_deg") else 1.0)
              for q, v in scales.items()}
    plates, plate_source = _plates(args, plan)
    paper = presets.soil("clay-w20" if "w20" in args.soil else "clay-w15")
    from diffterra.sph import SPH_SOILS

    lab = SPH_SOILS[args.soil]
    soil0 = dt.Soil(kc=paper.kc, kphi=paper.kphi, n=paper.n, c=float(lab.c),
                    phi=float(lab.phi), K=paper.K)
    start = [0.4, 0.1, 0.1, -3000.0, 1.5e5, 0.1, 0.0]   # extra: n1, m, h [m] start at 0
    results = {}
    for v in Variant:
        f = fit(v, grid, plates, scales, soil0, start, args.plate_scale)
        f["in"] = errors(f["params"], grid, v, soil0)
        f["out"] = errors(f["params"], held, v, soil0) if held else None
        results[v] = f
        print(f"{v.value}: reduced χ² {f['chi2'] / f['dof']:.1f}", flush=True)

    pct = lambda x: f"{100 * x:.1f} %"  # noqa: E731
    lines = ["# The paper's Bekker–Wong form against the 3D SPH wheel, and one-term variants",
             "",
             "Generated by `python benchmarks/studies/bench_model_form.py"
             + (f" --soil {args.soil}" if args.soil != ap.get_default("soil") else "")
             + (f" --plates {os.path.relpath(args.plates)}" if args.plates else "")
             + (f" --plate-scale {args.plate_scale:g}" if args.plate_scale != 0.01 else "")
             + (f" --angle-factor {args.angle_factor:g}" if args.angle_factor != 1 else "")
             + (f" --out {os.path.relpath(args.out)}" if args.out != ap.get_default("out")
                else "") + "` (commit "
             f"{commit_of(os.path.dirname(RESULTS))}) on {platform.machine()}, "
             f"{time.strftime('%Y-%m-%d')}. Data: {len(grid)} {args.soil} grid rows of "
             f"`{os.path.relpath(args.grid)}`"
             + (f" and {len(held)} held-out rows of `{os.path.relpath(args.heldout)}` "
                "(predicted, not fitted)" if held else " (no held-out rows yet)")
             + f", {len(plates['width'])} plate points ({plate_source}), the 3D plan's "
             "settings and this solver version. Residual scales (the root mean square of the "
             "runs' standard errors): " + ", ".join(f"{k} {v:.3g}" for k, v in scales.items())
             + (f" (the angles' × {args.angle_factor:g})" if args.angle_factor != 1 else "")
             + f"; plates {100 * args.plate_scale:g} %. Fixed: c, φ of the SPH soil, the "
             "paper's K, b1 = 0.", "",
             "| form | reduced χ² | RMS scaled residual: sinkage / pull / torque / θf / θm / "
             "θr / plates | in-sample error: sinkage / pull / torque / \\|ΔDP\\|/W | held-out "
             "error: sinkage / pull / torque / \\|ΔDP\\|/W | parameters (on a bound) |",
             "|---|---:|---|---|---|---|"]
    for v, f in results.items():
        p = f["params"]
        (zi, di, ti), wi, _ = f["in"]
        out = "—"
        if f["out"] is not None:
            (zo, do, to), wo, _ = f["out"]
            out = f"{pct(zo)} / {pct(do)} / {pct(to)} / {pct(wo)}"
        extra = {Variant.EXPONENT: f", n1 {p[6]:.3g}", Variant.MODULUS: f", m {p[6]:.3g}",
                 Variant.FRONT_RISE: f", h {1e3 * p[6]:.1f} mm",
                 Variant.SHEAR_K: f", K {1e3 * p[6]:.1f} mm (paper {1e3 * soil0.K:g})",
                 Variant.INTERFACE_K: f", K {1e3 * p[6]:.1f} mm",
                 Variant.INTERFACE_SLIP: f", s0 {p[6]:.3g}"}
        lines.append(
            f"| {v.value} | {f['chi2'] / f['dof']:.1f} | "
            + " / ".join(f"{x:.1f}" for x in f["rms"]) + f" / {f['plate_rms']:.1f} | "
            f"{pct(zi)} / {pct(di)} / {pct(ti)} / {pct(wi)} | {out} | "
            f"a0 {p[0]:.3g}, a1 {p[1]:.3g}, b0 {p[2]:.3g}, kc {p[3]:.4g}, kφ {p[4]:.4g}, "
            f"n {p[5]:.3g}{extra.get(v, '')}"
            + (f" ({', '.join(f['on_bound'])})" if f["on_bound"] else "") + " |")
    best = min(results, key=lambda v: results[v]["chi2"] / results[v]["dof"])
    obs = _observed(grid)
    for v in dict.fromkeys((Variant.PAPER, best)):
        _, _, pred = results[v]["in"]
        lines += ["", f"{'The paper' if v is Variant.PAPER else 'The lowest χ²'}'s form"
                  + ("" if v is Variant.PAPER else f" ({v.value})")
                  + ", per condition (SPH → fitted Bekker–Wong):", "",
                  "| condition | sinkage [mm] | drawbar pull [N] | torque [N·m] | θf [°] | θm [°] "
                  "| θr [°] |", "|---|---|---|---|---|---|---|"]
        for i, r in enumerate(grid):
            cells = [f"{1e3 * obs[0, i]:.1f} → {1e3 * pred[0, i]:.1f}",
                     f"{obs[1, i]:.0f} → {pred[1, i]:.0f}",
                     f"{obs[2, i]:.0f} → {pred[2, i]:.0f}"]
            cells += [f"{math.degrees(obs[k, i]):.1f} → {math.degrees(pred[k, i]):.1f}"
                      for k in (3, 4, 5)]
            lines.append(f"| {float(r['load_N']):g} N / {float(r['slip']):g} | "
                         + " | ".join(cells) + " |")
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
