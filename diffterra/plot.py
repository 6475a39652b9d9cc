"""Matplotlib figures: rim stresses with the contact angles marked, and slip curves."""

from __future__ import annotations

import numpy as np

from ._optional import require
from ._sinkage import solve
from ._wheel_soil import contact_stresses

plt = require("matplotlib.pyplot", "diffterra.plot")


def rim_stresses(wheel, soil, angles, *, load, slip, ax=None, samples=400):
    """Plot σ(θ) and τ(θ) [kPa] against rim angle [deg] at the solved sinkage.

    θf, θm and θr are marked with vertical lines. Returns the matplotlib Axes.
    """
    sol = solve(wheel, soil, angles, load, slip)
    tf, tm, tr = (float(np.asarray(x)) for x in (sol.theta_f, sol.theta_m, sol.theta_r))
    theta = np.linspace(tr, tf, samples)
    sigma, tau = contact_stresses(wheel, soil, angles, sol.sinkage, slip, theta)
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.0))
    deg = np.degrees(theta)
    ax.plot(deg, np.asarray(sigma) / 1e3, label="normal stress σ")
    ax.plot(deg, np.asarray(tau) / 1e3, label="shear stress τ")
    for value, name, style in ((tf, "θf", "--"), (tm, "θm", ":"), (tr, "θr", "-.")):
        ax.axvline(np.degrees(value), color="k", ls=style, lw=0.8)
        ax.annotate(f"{name} = {np.degrees(value):.1f}°", (np.degrees(value), 0.0),
                    xytext=(2, 4), textcoords="offset points", rotation=90, fontsize=8)
    ax.set_xlabel("rim angle θ [deg] (0 = below the axle, + ahead)")
    ax.set_ylabel("stress [kPa]")
    ax.set_title(f"W = {float(load):g} N, s = {float(slip):g}, z = "
                 f"{1e3 * float(np.asarray(sol.sinkage)):.1f} mm")
    ax.legend()
    return ax


def slip_curves(wheel, soil, angles, *, load, slips=None, axes=None):
    """Plot drawbar pull [N], torque [N·m] and sinkage [mm] against slip at one load.

    Returns the array of three Axes.
    """
    slips = np.linspace(0.0, 0.6, 61) if slips is None else np.asarray(slips, dtype=float)
    sol = solve(wheel, soil, angles, load, slips)
    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, values, label in zip(
        axes,
        (sol.drawbar_pull, sol.torque, 1e3 * np.asarray(sol.sinkage)),
        ("drawbar pull Fx [N]", "torque T [N·m]", "sinkage z [mm]"),
    ):
        ax.plot(slips, np.asarray(values))
        ax.set_xlabel("slip s [-]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"W = {float(load):g} N")
    return axes
