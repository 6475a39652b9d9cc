"""Synthetic inputs with known contact geometry, for tests and the image-path benchmark.

- :func:`draw_contact_image`: a pixel drawing (grey disk, blue soil meeting the rim at known
  entry and exit angles, a red blob on the rim at a known angle), RGBA, transparent background.
- :func:`synthetic_wheel_state`: an SPH-like particle state (lattice particles, stress tensors)
  of a wheel in steady state, built from the Bekker–Wong rim stresses, so that the rendered image
  and the direct field extraction can be compared with a known answer.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["draw_contact_image", "synthetic_wheel_state"]

SOIL_BLUE = (0, 40, 230)
STRESS_RED = (220, 20, 0)


def draw_contact_image(radius_px: float, theta_f_deg: float, theta_r_deg: float,
                       theta_m_deg: float, *, aspect: float = 1.0, blob_px: float | None = None,
                       offset=(0.37, 0.61), grey: int = 128, rgba: bool = True):
    """Image of a wheel of `radius_px` [px] whose soil contact starts at θf and ends at θr, with
    a red (maximum-stress) blob on the rim at θm; angles [deg], model sign convention, wheel
    travelling to the right.

    The soil is the region below a horizontal surface through the entry point A ahead of the
    wheel, below a horizontal surface through the exit point C behind it, and below the rim in
    between. `aspect` < 1 squashes the wheel vertically (a deformed, non-circular tire); the
    centre sits `offset` pixels off the pixel grid. Returns `(image, truth)`, `truth` with
    `centre_px` (x, y) and `radius_px`.
    """
    r = float(radius_px)
    width, height = int(4 * r) + 20, int(2.6 * r) + 20
    cx, cy = 2 * r + 10 + offset[0], 1.1 * r + 10 + offset[1]
    tf, tr, tm = (math.radians(a) for a in (theta_f_deg, theta_r_deg, theta_m_deg))
    y_a, y_c = cy + r * math.cos(tf), cy + r * math.cos(tr)
    x_a, x_c = cx + r * math.sin(tf), cx + r * math.sin(tr)
    cols, rows = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    under_rim = cy + np.sqrt(np.maximum(r * r - (cols - cx) ** 2, 0.0))
    surface = np.where(cols >= x_a, y_a, np.where(cols <= x_c, y_c, under_rim))
    soil = rows >= surface
    image = np.zeros((height, width, 4), np.uint8)
    image[soil] = SOIL_BLUE + (255,)
    blob = max(3.0, 0.06 * r) if blob_px is None else float(blob_px)
    bx, by = cx + (r + 0.5 * blob) * math.sin(tm), cy + (r + 0.5 * blob) * math.cos(tm)
    image[np.hypot(cols - bx, rows - by) <= blob] = STRESS_RED + (255,)
    wheel = np.hypot(cols - cx, (rows - cy) / aspect) <= r
    image[wheel] = (grey, grey, grey, 255)
    if not rgba:
        image = image[..., :3].copy()
    return image, {"centre_px": (cx, cy), "radius_px": r}


def synthetic_wheel_state(wheel, soil, angles, load: float, slip: float, spacing: float, *,
                          density: float = 1800.0, k0: float = 0.5, decay: float = 0.3,
                          length: float = 1.5, depth: float = 1.0):
    """Particle state of a wheel in steady state on a soil bin, from the Bekker–Wong model.

    The sinkage and contact angles come from `diffterra.solve` (eqs. 1–15). Particles sit on a
    square lattice of `spacing` [m] (tops of the top row at the undisturbed surface z = 0), below
    the surface ahead of the wheel, below the rut behind it (the surface through the exit point)
    and outside the rim. Each particle's stress [Pa] is geostatic (σzz = −ρ g depth,
    σxx = σyy = k0·σzz) plus the rim stress of the model at the particle's rim angle, σ(θ)n⊗n +
    τ(θ)(n⊗t + t⊗n) and k0·σ laterally, decaying as exp(−δ/(decay·r)) with the distance δ from
    the rim. `length`, `depth`: bin half-length and depth in wheel radii.

    Returns a dict: positions (N, 2) [m], stress (N, 4) (σxx, σzz, σxz, σyy) [Pa], wheel_centre,
    wheel_radius, spacing, sinkage [m], and the model's angles theta_f/m/r_deg [deg]; plus
    theta_r_lattice_deg, the exit angle of the lattice-quantised rut surface.
    """
    import jax.numpy as jnp

    from .._sinkage import solve
    from .._wheel_soil import contact_stresses

    sol = solve(wheel, soil, angles, load, slip)
    r = float(wheel.radius)
    z = float(sol.sinkage)
    tf, tm, tr = float(sol.theta_f), float(sol.theta_m), float(sol.theta_r)
    zc = r - z
    z_exit = zc - r * math.cos(tr)
    xs = np.arange(-length * r, length * r, spacing) + 0.5 * spacing
    zs = -(np.arange(0.0, depth * r, spacing) + 0.5 * spacing)
    px, pz = (a.ravel() for a in np.meshgrid(xs, zs))
    top = pz + 0.5 * spacing
    d = np.hypot(px, pz - zc)
    keep = (d >= r) & np.where(px >= 0, top <= 1e-12, top <= z_exit + 1e-12)
    px, pz, d = px[keep], pz[keep], d[keep]
    theta = np.arctan2(px, -(pz - zc))
    sigma, tau = (np.asarray(a, dtype=float) for a in contact_stresses(
        wheel, soil, angles, sol.sinkage, slip, jnp.asarray(theta)))
    weight = np.exp(-(d - r) / (decay * r))
    nx, nz = px / d, (pz - zc) / d
    tx, tz = -nz, nx
    sn, st = sigma * weight, tau * weight
    surface = np.where(px >= 0, 0.0, z_exit)
    geo = -density * 9.81 * np.maximum(surface - pz, 0.0)
    sxx = k0 * geo - sn * nx * nx - k0 * sn * tx * tx - 2 * st * nx * tx
    szz = geo - sn * nz * nz - k0 * sn * tz * tz - 2 * st * nz * tz
    sxz = -sn * nx * nz - k0 * sn * tx * tz - st * (nx * tz + nz * tx)
    syy = k0 * geo - k0 * sn
    top_exit = np.floor(z_exit / spacing + 1e-9) * spacing  # highest lattice top ≤ z_exit
    theta_r_lattice = -math.degrees(math.acos(min(1.0, (zc - top_exit) / r)))
    return {
        "positions": np.stack([px, pz], axis=1),
        "stress": np.stack([sxx, szz, sxz, syy], axis=1),
        "wheel_centre": (0.0, zc),
        "wheel_radius": r,
        "spacing": float(spacing),
        "sinkage": z,
        "theta_f_deg": math.degrees(tf),
        "theta_m_deg": math.degrees(tm),
        "theta_r_deg": math.degrees(tr),
        "theta_r_lattice_deg": theta_r_lattice,
    }
