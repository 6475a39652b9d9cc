"""The paper's image path against direct extraction from the particle fields.

States: `diffterra.vision.synthetic_wheel_state` for the paper's 16 conditions (15 % / 20 %
clay, 5000 / 7000 N, slip 0.1–0.4; Table 4 angle coefficients, Bekker–Wong sinkage and rim
stresses, square lattice of `--spacing` m). The SPH solver's states replace them when that
issue lands. For each state:
- direct: `diffterra.sph.rim_stress_profile` + `contact_angles_from_rim` (rim particles' σn);
- image: `render_stress_image` (stress measure, colour map, pixels per metre) then
  `contact_angles_from_image` with the paper's thresholds;
- truth: the model's θf and θm; for θr the exit angle of the lattice-quantised rut surface.
Reported per configuration: mean |image − direct|, mean |image − truth|, mean |direct − truth|
per angle [deg], frames rejected, time per image (extraction; rendering separately).

SPH section (`--sph`): the solver's single-wheel runs (`diffterra.sph.wheel_run`, cached in
`--cache`, default `diffterra.sph.default_cache_dir()`); per snapshot of the steady window the
direct angles from the rim contact forces (`contact_angles_from_rim`: "loaded", σn > 2 % of
the peak, the solver's reported angles; and "touching", any contact force) against the image
path on the default rendering of that snapshot; per run the mean over the snapshots.

    python benchmarks/bench_vision.py [--spacing 0.01] [--sph] [--out benchmarks/results/vision.md]
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _report import write_report  # noqa: E402

import diffterra.presets as P  # noqa: E402
from diffterra import sph, vision  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CONDITIONS = list(itertools.product(("clay-w15", "clay-w20"), (5000.0, 7000.0),
                                    (0.1, 0.2, 0.3, 0.4)))
SOILS = {"clay-w15": P.CLAY_W15, "clay-w20": P.CLAY_W20}


def states(spacing, shell):
    out = []
    for name, load, slip in CONDITIONS:
        st = vision.synthetic_wheel_state(P.PAPER_WHEEL, SOILS[name], P.paper_angles(name, load),
                                          load, slip, spacing)
        prof = sph.rim_stress_profile(st["positions"], st["stress"], st["wheel_centre"],
                                      st["wheel_radius"], st["spacing"], shell=shell)
        st["direct"] = sph.contact_angles_from_rim(prof)
        st["truth"] = (st["theta_f_deg"], st["theta_m_deg"], st["theta_r_lattice_deg"])
        out.append(st)
    return out


def run_config(sts, measure, cmap, ppm, settings=None, levels=12):
    diffs_direct, diffs_truth, t_extract, t_render, rejected, reasons = [], [], [], [], 0, set()
    for st in sts:
        values = vision.stress_measure(st["stress"], measure, positions=st["positions"],
                                       wheel_centre=st["wheel_centre"])
        t0 = time.perf_counter()
        image, _ = vision.render_stress_image(
            st["positions"], values, st["wheel_centre"], st["wheel_radius"], st["spacing"],
            vision.RenderSettings(pixels_per_metre=ppm, cmap=cmap, levels=levels))
        t_render.append(time.perf_counter() - t0)
        vision.contact_angles_from_image(image, settings)  # warm caches
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            res = vision.contact_angles_from_image(image, settings)
            best = min(best, time.perf_counter() - t0)
        t_extract.append(best)
        if not res.valid:
            rejected += 1
            reasons.add(res.reason.split(":")[0].split("(")[0].strip())
            continue
        got = np.array([res.theta_f_deg, res.theta_m_deg, res.theta_r_deg])
        st.setdefault("image", {})[(measure, cmap, ppm, levels, id(settings))] = got
        diffs_direct.append(got - np.array(st["direct"]))
        diffs_truth.append(got - np.array(st["truth"]))
    mean_abs = (lambda d: np.mean(np.abs(d), axis=0) if d else np.full(3, np.nan))  # noqa: E731
    return {"vs_direct": mean_abs(diffs_direct), "vs_truth": mean_abs(diffs_truth),
            "max_vs_direct": (np.max(np.abs(diffs_direct), axis=0) if diffs_direct
                              else np.full(3, np.nan)),
            "rejected": rejected, "n": len(sts), "reasons": sorted(reasons),
            "extract_ms": 1e3 * float(np.median(t_extract)),
            "render_ms": 1e3 * float(np.median(t_render)),
            "radius_px": P.PAPER_WHEEL.radius * ppm}


# the paper's grid on the 20 % clay: the runs of `python -m diffterra.calibrate` (same cache)
SPH_CONDITIONS = [("clay-w20", load, slip) for load in (5000.0, 7000.0)
                  for slip in (0.1, 0.2, 0.3, 0.4)]


def sph_section(cache):
    """Markdown lines: image path vs direct extraction on SPH wheel snapshots."""
    configs = [("default (paper's blue soil rule)", vision.ExtractionSettings()),
               ("soil = any colour", vision.ExtractionSettings(soil_colour="any")),
               ("any colour, loaded exit (C: rim colour above the lowest band)",
                vision.ExtractionSettings(soil_colour="any", exit_rule="loaded")),
               ("any colour, loaded exit, rim band 0.5 px",
                vision.ExtractionSettings(soil_colour="any", exit_rule="loaded",
                                          rim_band_px=0.5))]
    rows, frame_rows, geometric, theta_m_rows = [], [], [], []
    per_config = {label: {"frame": {"loaded": [], "touching": []}, "run": [], "rejected": 0,
                          "n": 0, "ms": [], "reasons": set()} for label, _ in configs}
    for name, load, slip in SPH_CONDITIONS:
        run = sph.wheel_run(name, load=load, slip=slip, cache_dir=cache, progress=True)
        direct = {"loaded": [], "touching": []}
        for k in range(len(run.snapshots)):
            prof = run.profile(k)
            direct["loaded"].append(sph.contact_angles_from_rim(prof))
            direct["touching"].append(sph.contact_angles_from_rim(prof, threshold=0.0))
        run_direct = np.array([run.summary[f"theta_{a}_deg"] for a in "fmr"])
        field_m = np.array([sph.contact_angles_from_rim(run.stress_profile(k),
                                                        theta_m_rule="top_band")[1]
                            for k in range(len(run.snapshots))])
        geometric.append([[rim_reach(snap, run.radius, run.spacing, delta)
                           for delta in TOLERANCES_M] for snap in run.snapshots])
        images = [run.image(k) for k in range(len(run.snapshots))]
        for label, settings in configs:
            acc = per_config[label]
            got, frame_m = [], []
            for k, image in enumerate(images):
                t0 = time.perf_counter()
                res = vision.contact_angles_from_image(image, settings)
                acc["ms"].append(1e3 * (time.perf_counter() - t0))
                acc["n"] += 1
                frame_m.append(res.theta_m_deg if res.valid else np.nan)
                if not res.valid:
                    acc["rejected"] += 1
                    acc["reasons"].add(res.reason.split(":")[0].split("(")[0].strip())
                    continue
                a = np.array([res.theta_f_deg, res.theta_m_deg, res.theta_r_deg])
                got.append(a)
                for kind in ("loaded", "touching"):
                    acc["frame"][kind].append(a - np.array(direct[kind][k]))
            if label == configs[-1][0]:
                theta_m_rows.append((name, load, slip, np.array(frame_m),
                                     np.array(direct["loaded"])[:, 1], field_m))
            mean_img = np.mean(got, axis=0) if got else np.full(3, np.nan)
            acc["run"].append(mean_img - run_direct)
            rows.append((name, load, slip, label, run_direct, mean_img, len(got),
                         len(images), run.summary["sinkage_m"]))
        frame_rows.append((name, load, slip, np.mean(direct["loaded"], axis=0),
                           np.mean(direct["touching"], axis=0)))
    out = ["", "## SPH wheel runs", "",
           "`diffterra.sph.wheel_run` at the default resolution (dx = 20 mm, paper wheel, "
           "0.5 m/s, 0.8 m travel), last 8 of 40 frames (the steady window); default rendering "
           "(radial stress, kernel-interpolated field, jet, 12 levels, 500 px/m). Direct: "
           "the rim contact forces, \"loaded\" = σn > 2 % of the peak (the run's reported "
           "angles, from the frame-averaged profile), \"touching\" = any contact force "
           "(per frame, averaged). Image: mean over the accepted frames. Angles θf / θm / θr "
           "[deg].", "",
           "| soil | load [N] | slip | sinkage [mm] | direct loaded | direct touching "
           "(frame mean) | image, blue rule | image, any colour | accepted (blue / any) |",
           "|---|---:|---:|---:|---|---|---|---|---|"]
    by_cond = {}
    for name, load, slip, label, run_direct, mean_img, ok, n, z in rows:
        by_cond.setdefault((name, load, slip), {})[label] = (run_direct, mean_img, ok, n, z)
    for (name, load, slip, _, touch), (key, d) in zip(frame_rows, by_cond.items()):
        (rd, m_blue, ok_b, n, z), (_, m_any, ok_a, _, _) = (d[configs[0][0]],
                                                              d[configs[1][0]])
        out.append(f"| {name} | {load:.0f} | {slip:.1f} | {1e3 * z:.1f} | {fmt3(rd)} | "
                   f"{fmt3(touch)} | {fmt3(m_blue)} | {fmt3(m_any)} | {ok_b}/{n} / {ok_a}/{n} |")
    out += ["", "| image configuration | per frame: mean \\|image − loaded\\| | per frame: "
            "mean \\|image − touching\\| | per run: mean \\|image mean − reported\\| | "
            "max over runs | rejected | extract [ms] |", "|---|---|---|---|---|---|---|"]
    for label, _ in configs:
        acc = per_config[label]
        f = {k: (np.mean(np.abs(v), axis=0) if v else np.full(3, np.nan))
             for k, v in acc["frame"].items()}
        runs = np.array(acc["run"])
        okr = np.isfinite(runs).all(axis=1)
        rej = f"{acc['rejected']}/{acc['n']}" + (
            f" ({'; '.join(sorted(acc['reasons']))})" if acc["reasons"] else "")
        out.append(f"| {label} | {fmt3(f['loaded'])} | {fmt3(f['touching'])} | "
                   f"{fmt3(np.mean(np.abs(runs[okr]), axis=0)) if okr.any() else 'n/a'} | "
                   f"{fmt3(np.max(np.abs(runs[okr]), axis=0)) if okr.any() else 'n/a'} | "
                   f"{rej} | {np.median(acc['ms']):.1f} |")
    out += ["", f"θm of the last configuration ({configs[-1][0]}) against two direct "
            "references, per run (8 frames): the rim contact forces' smoothed peak (the run's "
            "θm) and the σn-weighted centroid of the top 1/12 of the soil's radial stress σrr "
            "next to the rim (`rim_stress_profile`, `theta_m_rule=\"top_band\"`: the field and "
            "colour band the image's B is read from). Gap: mean over the frames of image − "
            "direct ± its standard error (sd of the per-frame difference / √8). "
            "`benchmarks/results/frames.md` repeats this with 32 frames per run.", "",
            "| soil | load [N] | slip | image θm | contact peak θm | gap | σrr top-band θm | "
            "gap |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    gaps = {"contact": [], "field": []}
    for name, load, slip, img_m, contact_m, field_m in theta_m_rows:
        cells = []
        for key, ref in (("contact", contact_m), ("field", field_m)):
            d = img_m - ref
            d = d[np.isfinite(d)]
            se = d.std(ddof=1) / np.sqrt(d.size)
            gaps[key].append((d.mean(), se))
            cells += [f"{np.nanmean(ref):.2f}", f"{d.mean():+.2f} ± {se:.2f}"]
        out.append(f"| {name} | {load:.0f} | {slip:.1f} | {np.nanmean(img_m):.2f} | "
                   + " | ".join(cells) + " |")
    summary = []
    for key, label in (("contact", "contact peak"), ("field", "σrr top band")):
        a = np.array(gaps[key])
        beyond = int((np.abs(a[:, 0]) > 2 * a[:, 1]).sum())
        summary.append(f"vs {label} {np.mean(np.abs(a[:, 0])):.2f}° (max "
                       f"{np.max(np.abs(a[:, 0])):.2f}°, {beyond}/{len(a)} runs beyond 2 SE)")
    out += ["", "Mean |gap| " + "; ".join(summary) + "."]
    g = np.array(geometric)          # (runs, frames, tolerances, 2): θf, θr per frame
    out += ["", "How sharp is the contact behind the wheel? The rim's geometric reach: the "
            "front-most / rear-most particle whose centre lies within dx/2 + δ of the rim (δ = 0 "
            "is the solver's contact: its penalty acts below dx/2), mean over the 64 frames. "
            "The image sees contact to about one pixel (2 mm at 500 px/m) plus the rim band.", "",
            "| δ [mm] | θf [deg] | θr [deg] |", "|---:|---:|---:|"]
    for j, delta in enumerate(TOLERANCES_M):
        out.append(f"| {1e3 * delta:.1f} | {np.mean(g[:, :, j, 0]):.2f} | "
                   f"{np.mean(g[:, :, j, 1]):.2f} |")
    out += ["", "θf moves by tenths of a degree per millimetre of tolerance, θr by degrees: "
            "behind the wheel the rebounding clay stays within a fraction of a millimetre of "
            "the rim over several degrees, so the rear-most contact is not a geometric feature "
            "an image can resolve; only a force (stress) threshold defines it. The image "
            "path's θr (the paper's rule) is the geometric reach at about one pixel, not the "
            "loaded exit angle; `exit_rule=\"loaded\"` reads the exit from the stress colours "
            "instead (the rows above)."]
    return out


TOLERANCES_M = (0.0, 0.5e-3, 1e-3, 2e-3, 4e-3)


def rim_reach(snapshot, radius, spacing, delta):
    """(θf, θr) [deg]: front-most and rear-most soil particle (|θ| < 90°) whose centre lies
    within radius + spacing/2 + delta [m] of the wheel centre (NaN if none)."""
    rel = snapshot["positions"] - np.asarray(snapshot["wheel_centre"])
    d = np.hypot(rel[:, 0], rel[:, 1]) - radius - 0.5 * spacing
    theta = np.degrees(np.arctan2(rel[:, 0], -rel[:, 1]))
    sel = theta[(d < delta) & (np.abs(theta) < 90.0)]
    return (float(sel.max()), float(sel.min())) if sel.size else (np.nan, np.nan)


def fmt3(a):
    return " / ".join(f"{x:.2f}" for x in a)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.01, help="particle spacing [m]")
    ap.add_argument("--shell", type=float, default=None,
                    help="rim particles: centre within shell·dx of the rim (default: "
                         "rim_stress_profile's)")
    ap.add_argument("--sph", action="store_true",
                    help="add the SPH wheel runs (about 3 min per run on 2 cores, cached)")
    ap.add_argument("--cache", default=None, help="SPH run cache directory")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "vision.md"))
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import inspect

    shell = (inspect.signature(sph.rim_stress_profile).parameters["shell"].default
             if args.shell is None else args.shell)
    sts = states(args.spacing, shell)
    direct_vs_truth = np.mean([np.abs(np.subtract(s["direct"], s["truth"])) for s in sts], axis=0)
    print(f"{len(sts)} states built in {time.perf_counter() - t0:.1f} s "
          f"({len(sts[0]['positions'])} particles each, dx = {args.spacing * 1e3:.0f} mm)")

    configs = [("radial", "jet", 500.0, None, 12, "default resolution, radial stress"),
               ("mises", "jet", 500.0, None, 12, "von Mises"),
               ("pressure", "jet", 500.0, None, 12, "pressure"),
               ("radial", "turbo", 500.0, vision.ExtractionSettings(cmap="turbo"), 12, "turbo"),
               ("radial", "jet", 500.0, None, 0, "continuous colours"),
               ("radial", "jet", 250.0, None, 12, "half resolution"),
               ("radial", "jet", 1000.0, None, 12, "double resolution"),
               ("radial", "jet", 500.0, vision.ExtractionSettings(max_stress_rule="centroid"),
                12, "B = whole red region"),
               ("radial", "jet", 500.0, vision.ExtractionSettings(refine_px=0), 12,
                "raw band pixel (no refinement)"),
               ("mises", "jet", 500.0, vision.ExtractionSettings(soil_colour="any"), 12,
                "von Mises, soil = any colour")]
    rows = []
    for measure, cmap, ppm, settings, levels, label in configs:
        r = run_config(sts, measure, cmap, ppm, settings, levels)
        rows.append((label, measure, cmap, ppm, levels, r))
        print(f"{label:34s} |img−direct| θf/θm/θr {fmt3(r['vs_direct'])}  |img−truth| "
              f"{fmt3(r['vs_truth'])}  rejected {r['rejected']}/{r['n']}  "
              f"{r['extract_ms']:.1f} ms/image")

    lines = [
        "# Image-based contact angles vs direct extraction",
        "",
        f"Generated by `python benchmarks/bench_vision.py --spacing {args.spacing}"
        f"{'' if args.shell is None else f' --shell {args.shell}'}"
        f"{' --sph' if args.sph else ''}` on "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, "
        f"{time.strftime('%Y-%m-%d')}.",
        "",
        "States: `vision.synthetic_wheel_state` for the paper's 16 conditions (15 %/20 % clay, "
        "5000/7000 N, slip 0.1–0.4), paper wheel (r = 0.4154 m), particle spacing "
        f"{args.spacing * 1e3:.0f} mm, {len(sts[0]['positions'])} particles (the SPH runs "
        "follow in their own section with `--sph`). Truth: the model's θf, θm; for θr the "
        "exit angle of the lattice-quantised rut surface. Angles in degrees, mean over the "
        "accepted frames of θf / θm / θr.",
        "",
        f"Direct extraction (σn of the rim particles, centres within {shell:g}·dx of the rim) "
        f"against truth: {fmt3(direct_vs_truth)}.",
        "",
        "| configuration | measure | cmap | px/m | r [px] | levels | mean \\|image − direct\\| "
        "| max \\|image − direct\\| | mean \\|image − truth\\| | rejected | extract [ms] | "
        "render [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, measure, cmap, ppm, levels, r in rows:
        rej = f"{r['rejected']}/{r['n']}" + (f" ({'; '.join(r['reasons'])})" if r["reasons"]
                                             else "")
        lines.append(f"| {label} | {measure} | {cmap} | {ppm:.0f} | {r['radius_px']:.0f} | "
                     f"{levels or 'continuous'} | {fmt3(r['vs_direct'])} | "
                     f"{fmt3(r['max_vs_direct'])} | {fmt3(r['vs_truth'])} | {rej} | "
                     f"{r['extract_ms']:.1f} | {r['render_ms']:.0f} |")
    # sensitivity of the comparison to which particles count as rim particles
    lines += ["", "Direct extraction's rim shell (particles whose centre lies within shell·dx "
              "of the rim; the SPH contact acts below dx/2, a lattice row reaches 0.71·dx at "
              "45°), default image configuration:", "",
              "| shell / dx | mean \\|image − direct\\| | mean \\|direct − truth\\| |",
              "|---:|---|---|"]
    m0, c0, p0, s0, l0, _ = configs[0]
    key = (m0, c0, p0, l0, id(s0))
    for sh in (0.6, 0.75, 1.0):
        d_img, d_tru = [], []
        for st in sts:
            prof = sph.rim_stress_profile(st["positions"], st["stress"], st["wheel_centre"],
                                          st["wheel_radius"], st["spacing"], shell=sh)
            direct = np.array(sph.contact_angles_from_rim(prof))
            d_tru.append(np.abs(direct - np.array(st["truth"])))
            if key in st.get("image", {}):
                d_img.append(np.abs(st["image"][key] - direct))
        lines.append(f"| {sh:g} | {fmt3(np.mean(d_img, axis=0))} | "
                     f"{fmt3(np.mean(d_tru, axis=0))} |")
    d = rows[0][5]
    lines += [
        "",
        f"Target (issue): within 1° of direct extraction at the default resolution and under "
        f"20 ms per image. Default row: mean |image − direct| {fmt3(d['vs_direct'])}°, "
        f"{d['extract_ms']:.1f} ms per image.",
        "",
        "Reading the θr column: the rut surface meets the rim at a shallow angle (θr ≈ −5° to "
        "−13°), where one particle of vertical uncertainty is dx / (r sin|θr|) ≈ "
        f"{np.degrees(args.spacing / (P.PAPER_WHEEL.radius * np.sin(np.radians(9)))):.0f}° "
        "for θr = −9°: both the image and the rim particles resolve θr only to that, so θr "
        "differences there measure the particle size, not the image path.",
    ]
    if args.sph:
        lines += sph_section(args.cache or sph.default_cache_dir())
    write_report(lines, args.out, echo=False)


if __name__ == "__main__":
    main()
