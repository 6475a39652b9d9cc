"""Image path against direct extraction as more frames are averaged (issue 5).

Eight single-wheel runs (clay-w20, 5000 and 7000 N, slip 0.1–0.4, default dx 20 mm, paper
wheel, 0.8 m travel) with 80 output frames, the last 32 kept (11.8 mm of travel per frame).
For each kept frame, the image path (`soil_colour="any", exit_rule="loaded"`, rim band 0.5 px
and the default 1.5 px) against two direct references read from the same particle state:

- **contact forces**: `contact_angles_from_rim(run.profile(k))`, the solver's rim contact
  forces (θf / θr: front- / rear-most rim particle above 2 % of the peak; θm: smoothed peak),
  the default direct angles of `diffterra.sph` and of the calibration;
- **soil σrr field**: `run.stress_angles(k)` (`contact_angles_from_rim` on
  `run.stress_profile(k)`, threshold 1/12, `theta_m_rule="top_band"`), the soil's own radial
  stress next to the rim, the field the image is coloured by, with the image's own levels
  (θr: the rear-most rim particle above the lowest of 12 colour bands, as
  `exit_rule="loaded"`; θm: centroid of the top band, as B).

Reported per angle: the gap (image − direct) averaged over blocks of 8, 16 and 32 consecutive
frames, its standard error (frame-to-frame sd of the difference / √frames), and how many
blocks differ by more than 2 SE; the per-frame difference; the frame-to-frame spread of each
path. SPH runs are cached (`--cache`, default `diffterra.sph.default_cache_dir()`): about
4 min per run from empty.

    python benchmarks/bench_frames.py [--cache DIR] [--frames 80] [--kept 32]
                                      [--out benchmarks/results/frames.md]
"""

from __future__ import annotations

import argparse
import os
import platform

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _report import write_report  # noqa: E402

from diffterra import sph, vision  # noqa: E402
from diffterra.sph._scenes import WHEEL_RAMP_S, WHEEL_SETTLE_S  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
LOADS = (5000.0, 7000.0)
SLIPS = (0.1, 0.2, 0.3, 0.4)
KEPT = 32
BANDS = {"rim band 0.5 px": 0.5, "rim band 1.5 px (default)": 1.5}
REFS = ("contact forces", "soil σrr field")


def angles(cache, frames=80, kept=KEPT):
    """{(load, slip): ({reference: direct (F, 3)}, {band label: image (F, 3)}, summary)};
    NaN rows: rejected frames."""
    out = {}
    for load in LOADS:
        for slip in SLIPS:
            run = sph.wheel_run("clay-w20", load=load, slip=slip, frames=frames, snapshots=kept,
                                cache_dir=cache, progress=True)
            kept_frames = range(len(run.snapshots))
            direct = {
                "contact forces": np.array(
                    [sph.contact_angles_from_rim(run.profile(k)) for k in kept_frames], float),
                "soil σrr field": np.array([run.stress_angles(k) for k in kept_frames], float)}
            images = {}
            for label, band in BANDS.items():
                settings = vision.ExtractionSettings(soil_colour="any", exit_rule="loaded",
                                                     rim_band_px=band)
                rows = []
                for r in run.image_angles(settings):
                    rows.append((r.theta_f_deg, r.theta_m_deg, r.theta_r_deg) if r.valid
                                else (np.nan,) * 3)
                images[label] = np.array(rows, float)
            out[(load, slip)] = (direct, images, run.summary)
    return out


def block_gaps(data, label, ref, block):
    """(gap, SE) arrays (blocks, 3) [deg]: mean(image − direct) over each block of `block`
    consecutive frames of every run, and its standard error."""
    gaps, ses = [], []
    for direct, img, _ in data.values():
        diff = img[label] - direct[ref]
        for b in range(0, len(diff), block):
            blk = diff[b:b + block]
            n = np.isfinite(blk).sum(0)
            gaps.append(np.nanmean(blk, 0))
            ses.append(np.nanstd(blk, 0, ddof=1) / np.sqrt(n))
    return np.array(gaps), np.array(ses)


def fmt(v):
    return " / ".join(f"{x:.2f}" for x in v)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=sph.default_cache_dir())
    ap.add_argument("--frames", type=int, default=80,
                    help="output frames over settling, ramp and the 0.8 m of travel")
    ap.add_argument("--kept", type=int, default=KEPT, help="last frames kept and compared")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "frames.md"))
    args = ap.parse_args(argv)
    if not 8 <= args.kept <= args.frames:
        ap.error(f"--kept must lie in 8..--frames, got {args.kept}")
    kept = args.kept
    data = angles(args.cache, args.frames, kept)
    d = sph.wheel_run.__kwdefaults__
    per_frame = 1e3 * (d["speed"] * (WHEEL_SETTLE_S + WHEEL_RAMP_S) + d["travel"]) / args.frames
    lines = ["# Image path vs direct extraction against the number of frames averaged", "",
             f"Generated by `python benchmarks/bench_frames.py` on "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores. "
             f"clay-w20, 5000 and 7000 N, slip 0.1–0.4 ({len(data)} runs), dx 20 mm, "
             f"{args.frames} frames over 0.8 m (~{per_frame:.1f} mm of travel per frame), the "
             f"last {kept} kept; image (500 px/m, jet, 12 levels, σrr): "
             "any-colour soil, loaded exit. Angles θf / θm / θr [deg].", "",
             "Two direct references from the same particle state: **contact forces** (the "
             "solver's rim contact forces: θf / θr above 2 % of the peak, θm the smoothed peak; "
             "the default direct angles) and the **soil σrr field** (the soil's radial stress "
             "next to the rim, the field the image is coloured by, read with the image's own "
             "levels: θf / θr above the lowest of 12 bands, θm the top band's centroid). Gap = "
             "mean(image − direct) over a block of consecutive frames; SE = frame-to-frame sd "
             "of the difference / √frames. The σrr field is the matched reference for θm "
             "only: its rim particles lie up to 0.75 dx (15 mm, 7.5 px) outside the rim, where "
             "the bow wave ahead and the rebounding clay behind carry compressive σrr above "
             "1/12 of the peak without touching the wheel, so its θf / θr run up to 25° wide "
             "of any contact (12–13° on average); the image's A and loaded C are read in a "
             "0.5–1.5 px band at the rim, like the contact forces.", "",
             "| image settings | direct reference | frames averaged | mean \\|gap\\| | "
             "max \\|gap\\| | mean SE | blocks \\|gap\\| > 2 SE |",
             "|---|---|---:|---|---|---|---|"]
    for label in BANDS:
        for ref in REFS:
            for block in sorted({8, 16, 32, kept} - {b for b in (16, 32) if b > kept}):
                g, se = block_gaps(data, label, ref, block)
                out = " / ".join(f"{int(k)}" for k in (np.abs(g) > 2 * se).sum(0))
                lines.append(f"| {label} | {ref} | {block} | {fmt(np.abs(g).mean(0))} | "
                             f"{fmt(np.abs(g).max(0))} | {fmt(se.mean(0))} | {out} of "
                             f"{len(g)} |")
    lines += ["", f"Pooled over the runs ({kept} frames each): mean gap (signed) ± its standard "
              "error over the runs, i.e. the image path's systematic offset.", "",
              "| image settings | direct reference | mean gap ± SE θf | θm | θr |",
              "|---|---|---|---|---|"]
    for label in BANDS:
        for ref in REFS:
            g, _ = block_gaps(data, label, ref, kept)
            cells = [f"{m:+.2f} ± {s:.2f}" for m, s in
                     zip(g.mean(0), g.std(0, ddof=1) / np.sqrt(len(g)))]
            lines.append(f"| {label} | {ref} | " + " | ".join(cells) + " |")
    lines += ["", "| image settings | direct reference | per frame \\|image − direct\\| | "
              "rejected |", "|---|---|---|---:|"]
    for label in BANDS:
        for ref in REFS:
            fr = np.concatenate([np.abs(img[label] - direct[ref])
                                 for direct, img, _ in data.values()])
            lines.append(f"| {label} | {ref} | {fmt(np.nanmean(fr, 0))} | "
                         f"{int(np.isnan(fr[:, 0]).sum())}/{len(fr)} |")
    lines += ["", "| load [N] | slip | sinkage [mm] | steady | frame std, contact forces | "
              f"frame std, σrr field | frame std, image (0.5 px) | {kept}-frame gap to σrr field "
              "(0.5 px) |", "|---:|---:|---:|---|---|---|---|---|"]
    for (load, slip), (direct, img, summary) in data.items():
        gap = np.nanmean(img["rim band 0.5 px"] - direct["soil σrr field"], 0)
        lines.append(f"| {load:.0f} | {slip:g} | {1e3 * summary['sinkage_m']:.1f} | "
                     f"{summary['steady']} | {fmt(np.nanstd(direct['contact forces'], 0))} | "
                     f"{fmt(np.nanstd(direct['soil σrr field'], 0))} | "
                     f"{fmt(np.nanstd(img['rim band 0.5 px'], 0))} | {fmt(gap)} |")
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
