"""Figure of a fit: observed vs fitted traction, sinkage and contact angles against slip, and
the plate curves. Matplotlib; no backend is forced (the CLI picks Agg itself)."""

from __future__ import annotations

import math

import numpy as np

import diffterra as dt

from ._data import Observations, PlateCurves


def _conditions(obs: Observations, limit=6):
    keys = sorted({(float(w), float(r), float(b)) for w, r, b in zip(
        obs.load, obs.wheel_radius, obs.wheel_width)})
    return keys[:limit]


def _curves(soil, angles, key, slips):
    load, radius, width = key
    sol = dt.solve(dt.Wheel(radius, width), soil, angles, load, slips, throw=False)
    return {q: np.where(np.asarray(sol.converged), np.asarray(getattr(sol, q)), np.nan)
            for q in ("sinkage", "drawbar_pull", "theta_f", "theta_m", "theta_r")}


def plot_fit(obs: Observations, plates: PlateCurves | None, models: dict, *, title=None):
    """Figure with 4 panels. `models`: {label: (soil, angles)} drawn as lines (the first
    solid, the others dashed). Returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    ax_fx, ax_z, ax_th, ax_p = axes.ravel()
    lo = min(0.0, float(obs.slip.min()))
    hi = max(0.5, float(obs.slip.max()))
    slips = np.linspace(max(lo, -0.9), hi, 41)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    keys = _conditions(obs)
    for k, key in enumerate(keys):
        colour = colours[k % len(colours)]
        sel = ((obs.load == key[0]) & (obs.wheel_radius == key[1])
               & (obs.wheel_width == key[2]))
        label = f"W = {key[0]:g} N" + (f", b = {key[2]:g} m" if len(
            {kk[2] for kk in keys}) > 1 else "")
        ax_fx.plot(obs.slip[sel], obs.drawbar_pull[sel], "o", color=colour, label=label)
        ax_z.plot(obs.slip[sel], 1e3 * obs.sinkage[sel], "o", color=colour)
        for q, marker in (("theta_f", "o"), ("theta_m", "s"), ("theta_r", "^")):
            ax_th.plot(obs.slip[sel], np.degrees(getattr(obs, q)[sel]), marker, color=colour,
                       mfc="none" if q != "theta_f" else colour)
        for m, (name, (soil, angles)) in enumerate(models.items()):
            c = _curves(soil, angles, key, slips)
            style = "-" if m == 0 else "--"
            lab = name if k == 0 else None
            ax_fx.plot(slips, c["drawbar_pull"], style, color=colour, label=lab)
            ax_z.plot(slips, 1e3 * c["sinkage"], style, color=colour, label=lab)
            for q in ("theta_f", "theta_m", "theta_r"):
                ax_th.plot(slips, np.degrees(c[q]), style, color=colour, lw=1)
    ax_fx.set(xlabel="slip s [-]", ylabel="drawbar pull Fx [N]", title="traction (eq. 10)")
    ax_z.set(xlabel="slip s [-]", ylabel="sinkage z [mm]", title="sinkage (eq. 12)")
    ax_th.set(xlabel="slip s [-]", ylabel="angle [deg]",
              title="θf (●), θm (■), θr (▲)  (eqs. 5–7)")
    ax_fx.legend(fontsize=8)
    ax_z.legend(fontsize=8)
    for ax in (ax_fx, ax_z, ax_th):
        ax.axhline(0, color="0.7", lw=0.5)
        ax.grid(alpha=0.3)
    if plates is not None and len(plates):
        z = np.linspace(0, plates.sinkage.max() * 1.05, 60)
        for k, b in enumerate(plates.widths()):
            colour = colours[k % len(colours)]
            sel = plates.width == b
            ax_p.plot(1e3 * plates.sinkage[sel], 1e-3 * plates.pressure[sel], "o", color=colour,
                      label=f"b = {1e3 * b:g} mm")
            for m, (name, (soil, _)) in enumerate(models.items()):
                k_b = float(soil.kc) / b + float(soil.kphi)
                if math.isfinite(k_b):
                    ax_p.plot(1e3 * z, 1e-3 * k_b * z ** float(soil.n), "-" if m == 0 else "--",
                              color=colour)
        ax_p.set(xlabel="sinkage z [mm]", ylabel="pressure p [kPa]",
                 title="plates: p = (kc/b + kφ) zⁿ (eq. 1)")
        ax_p.legend(fontsize=8)
        ax_p.grid(alpha=0.3)
    else:
        ax_p.axis("off")
        ax_p.text(0.5, 0.5, "no plate curves", ha="center", va="center")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
