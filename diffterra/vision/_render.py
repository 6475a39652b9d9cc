"""Stress-contour images of a particle state, in the visual language of the paper's figures.

The soil is drawn as a continuous field, the way an FE/SPH post-processor draws a contour
plot: particle values interpolated to the pixels by a Shepard-normalised Wendland C2 kernel
(h = 1.3 dx, the solver's), drawn over the particles' own cells (a dx × dx square around each
particle centre: the free surface dx/2 outside the outermost centres, where the particles'
volumes end, and soil touching the rim wherever a particle does; a kernel-density threshold
instead rounds the corner where the soil surface meets the rim by about h and, at dx = 40 mm,
hid the entry contact in most frames). `style="squares"` also colours each particle's square
by its own value. Colours: a stress measure on a blue-to-red Matplotlib colour map (banded like a
contour plot), the wheel a grey disk drawn on top, the background transparent. Physical
coordinates: x forward [m], z up [m]; image: x right, y down, `pixels_per_metre` pixels per metre.
"""

from __future__ import annotations

import dataclasses
import math
import os

import matplotlib
import numpy as np

__all__ = ["RenderSettings", "render_stress_image", "save_png", "stress_measure"]


@dataclasses.dataclass(frozen=True)
class RenderSettings:
    """Options of :func:`render_stress_image`.

    `vmin`/`vmax` [Pa] bound the colour scale (default: 0 and the field's maximum); `levels`
    bands (0 = continuous). `grey` is the wheel's RGB grey level (S = 0, V = grey). `style`:
    "kernel" (interpolated field, default) or "squares" (one dx × dx square per particle);
    `h_ratio`: kernel smoothing length / dx.
    """

    pixels_per_metre: float = 500.0
    cmap: str = "jet"
    levels: int = 12
    vmin: float | None = None
    vmax: float | None = None
    grey: int = 128
    margin_m: float = 0.02
    style: str = "kernel"
    h_ratio: float = 1.3

    def __post_init__(self):
        if self.style not in ("kernel", "squares"):
            raise ValueError(f"style must be 'kernel' or 'squares', got {self.style!r}")
        if not self.pixels_per_metre > 0:
            raise ValueError(f"pixels_per_metre must be positive, got {self.pixels_per_metre}")
        if self.levels < 0:
            raise ValueError(f"levels must be ≥ 0, got {self.levels}")
        matplotlib.colormaps[self.cmap]  # raises a clear KeyError listing the valid names


def stress_measure(stress, kind: str = "mises", *, positions=None, wheel_centre=None) -> np.ndarray:
    """A scalar stress measure [Pa] per particle from plane-strain stress components.

    `stress`: (N, 4) as (σxx, σzz, σxz, σyy) [Pa], tension positive (σyy out of plane), or (N, 3)
    without σyy (then taken as ν-free plane-stress σyy = 0). `kind`: "mises" (von Mises
    equivalent stress, Abaqus's default contour variable), "pressure" (p = −tr σ / 3, clipped at
    0), "vertical" (−σzz, compression positive) or "radial" (σrr = −n·σ·n, n the unit vector
    from `wheel_centre` to the particle at `positions`: the rim's normal stress direction, the
    stress whose peak defines θm in the model).
    """
    stress = np.asarray(stress, dtype=float)
    if stress.ndim != 2 or stress.shape[1] not in (3, 4):
        raise ValueError(f"stress must be (N, 3) or (N, 4), got {stress.shape}")
    sxx, szz, sxz = stress[:, 0], stress[:, 1], stress[:, 2]
    syy = stress[:, 3] if stress.shape[1] == 4 else np.zeros_like(sxx)
    if kind == "mises":
        return np.sqrt(0.5 * ((sxx - szz) ** 2 + (szz - syy) ** 2 + (syy - sxx) ** 2)
                       + 3.0 * sxz**2)
    if kind == "pressure":
        return np.maximum(-(sxx + szz + syy) / 3.0, 0.0)
    if kind == "vertical":
        return -szz
    if kind == "radial":
        if positions is None or wheel_centre is None:
            raise ValueError("the 'radial' measure needs positions and wheel_centre")
        rel = np.asarray(positions, dtype=float) - np.asarray(wheel_centre, dtype=float)
        norm = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-30)
        nx, nz = rel[:, 0] / norm, rel[:, 1] / norm
        return -(sxx * nx * nx + 2 * sxz * nx * nz + szz * nz * nz)
    raise ValueError(f"unknown stress measure {kind!r}: use 'mises', 'pressure', 'vertical' "
                     "or 'radial'")


def render_stress_image(positions, values, wheel_centre, wheel_radius, spacing,
                        settings: RenderSettings | None = None, *, bounds=None):
    """RGBA uint8 image of a soil particle state and a rigid wheel.

    **Arguments:**
    - `positions`: (N, 2) particle positions (x, z) [m].
    - `values`: (N,) stress measure [Pa] per particle (see :func:`stress_measure`).
    - `wheel_centre`: (x, z) [m]; `wheel_radius` [m].
    - `spacing`: particle spacing dx [m]; each particle covers a dx × dx square.
    - `bounds`: ((x_min, x_max), (z_min, z_max)) [m] of the picture; default the particles'
      extent and the wheel, plus `settings.margin_m`.

    Returns `(image, transform)`, `transform` a dict with `pixels_per_metre`, `x0`, `z0` (the
    physical coordinates of pixel centre (0, 0)) so that x_px = (x − x0)·ppm, y_px = (z0 − z)·ppm.
    """
    settings = settings or RenderSettings()
    positions = np.asarray(positions, dtype=float)
    values = np.asarray(values, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 2 or values.shape != positions.shape[:1]:
        raise ValueError(f"positions must be (N, 2) and values (N,), got {positions.shape}, "
                         f"{values.shape}")
    if not (spacing > 0 and wheel_radius > 0):
        raise ValueError("spacing and wheel_radius must be positive [m]")
    ppm = settings.pixels_per_metre
    xc, zc = map(float, wheel_centre)
    if bounds is None:
        m = settings.margin_m
        x_lo = min(positions[:, 0].min(), xc - wheel_radius) - m
        x_hi = max(positions[:, 0].max(), xc + wheel_radius) + m
        z_lo = min(positions[:, 1].min(), zc - wheel_radius) - m
        z_hi = max(positions[:, 1].max(), zc + wheel_radius) + m
    else:
        (x_lo, x_hi), (z_lo, z_hi) = bounds
    width, height = int(math.ceil((x_hi - x_lo) * ppm)), int(math.ceil((z_hi - z_lo) * ppm))
    if width * height > 50_000_000:
        raise ValueError(f"{width}×{height} px image: lower pixels_per_metre")
    x0, z0 = x_lo + 0.5 / ppm, z_hi - 0.5 / ppm

    px, py = (positions[:, 0] - x0) * ppm, (z0 - positions[:, 1]) * ppm
    if settings.style == "kernel":
        field = _kernel_field(px, py, values, spacing * ppm, settings.h_ratio, width,
                              height).ravel()
        soil = _square_mask(px, py, spacing * ppm, width, height).ravel()
    else:
        field, soil = _square_field(px, py, values, spacing * ppm, width, height)

    vmin = 0.0 if settings.vmin is None else settings.vmin
    vmax = (field[soil].max() if soil.any() else 1.0) if settings.vmax is None else settings.vmax
    scaled = np.clip((field - vmin) / max(vmax - vmin, 1e-30), 0.0, 1.0)
    if settings.levels:
        scaled = np.minimum(np.floor(scaled * settings.levels), settings.levels - 1)
        scaled = (scaled + 0.5) / settings.levels
    rgba = (matplotlib.colormaps[settings.cmap](scaled) * 255).round().astype(np.uint8)
    rgba[..., 3] = np.where(soil, 255, 0)
    rgba = rgba.reshape(height, width, 4)

    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    wheel = np.hypot(cols - (xc - x0) * ppm, rows - (z0 - zc) * ppm) <= wheel_radius * ppm
    rgba[wheel] = (settings.grey, settings.grey, settings.grey, 255)
    return rgba, {"pixels_per_metre": ppm, "x0": x0, "z0": z0}


def _square_field(px, py, values, dx_px, width, height):
    """Pixel centres inside a particle's dx × dx square take its value (mean if shared)."""
    half = 0.5 * dx_px
    total = np.zeros(width * height)
    count = np.zeros(width * height)
    reach = int(math.ceil(half))
    base_x, base_y = np.round(px).astype(int), np.round(py).astype(int)
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            ix, iy = base_x + dx, base_y + dy
            keep = ((np.abs(ix - px) <= half) & (np.abs(iy - py) <= half)
                    & (ix >= 0) & (ix < width) & (iy >= 0) & (iy < height))
            flat = iy[keep] * width + ix[keep]
            total += np.bincount(flat, weights=values[keep], minlength=width * height)
            count += np.bincount(flat, minlength=width * height)
    soil = count > 0
    return np.where(soil, total / np.maximum(count, 1), 0.0), soil


def _square_mask(px, py, dx_px, width, height):
    """(height, width) bool: pixel centres inside any particle's dx × dx square (the same
    pixels as `_square_field`), as a union of rectangles by a 2D difference array (O(N + px))."""
    half = 0.5 * dx_px
    x0 = np.clip(np.ceil(px - half), 0, width).astype(int)
    x1 = np.clip(np.floor(px + half) + 1, 0, width).astype(int)
    y0 = np.clip(np.ceil(py - half), 0, height).astype(int)
    y1 = np.clip(np.floor(py + half) + 1, 0, height).astype(int)
    keep = (x1 > x0) & (y1 > y0)
    x0, x1, y0, y1 = x0[keep], x1[keep], y0[keep], y1[keep]
    diff = np.zeros((height + 1, width + 1))
    np.add.at(diff, (y0, x0), 1.0)
    np.add.at(diff, (y0, x1), -1.0)
    np.add.at(diff, (y1, x0), -1.0)
    np.add.at(diff, (y1, x1), 1.0)
    return np.cumsum(np.cumsum(diff, axis=0), axis=1)[:height, :width] > 0.5


def _kernel_field(px, py, values, dx_px, h_ratio, width, height):
    """Shepard interpolation Σ W v / Σ W with a Wendland C2 kernel (support 2h), particles
    splatted bilinearly to the pixel grid and convolved with the kernel (cv2.filter2D); (height,
    width), 0 where no particle is within reach."""
    import cv2

    h = h_ratio * dx_px
    reach = int(math.ceil(2 * h))
    g = np.arange(-reach, reach + 1, dtype=float)
    q = np.hypot(g[:, None], g[None, :]) / h
    kern = np.where(q < 2, (1 - 0.5 * q) ** 4 * (2 * q + 1), 0.0)
    kern /= kern.sum()          # Σ over pixels = 1: a uniform density ρ smooths to ρ
    w = np.zeros((height, width))
    wv = np.zeros((height, width))
    ix, iy = np.floor(px).astype(int), np.floor(py).astype(int)
    fx, fy = px - ix, py - iy
    for ox, oy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                       (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        jx, jy = ix + ox, iy + oy
        keep = (jx >= 0) & (jx < width) & (jy >= 0) & (jy < height)
        np.add.at(w, (jy[keep], jx[keep]), wt[keep])
        np.add.at(wv, (jy[keep], jx[keep]), wt[keep] * values[keep])
    border = cv2.BORDER_CONSTANT
    dens = cv2.filter2D(w, cv2.CV_64F, kern, borderType=border)
    num = cv2.filter2D(wv, cv2.CV_64F, kern, borderType=border)
    return np.where(dens > 0, num / np.where(dens > 0, dens, 1.0), 0.0)


def save_png(path, image) -> None:
    """Write an RGB/RGBA uint8 image as PNG (alpha kept) with Matplotlib."""
    import matplotlib.image

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    matplotlib.image.imsave(os.fspath(path), np.asarray(image))
