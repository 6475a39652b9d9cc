"""Contact stresses along the rim and contact angles read directly from a particle state.

Post-processing (NumPy, outside jit) shared by the SPH wheel scene and the image-path comparison.
Physical coordinates: x forward [m], z up [m]; rim angle θ measured from the downward vertical
through the wheel centre, positive ahead (the model's convention, eq. 5 of the paper).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["RimProfile", "contact_angles_from_rim", "rim_stress_profile"]


@dataclasses.dataclass(frozen=True)
class RimProfile:
    """Rim stresses binned by angle: bin centres `theta_deg` [deg], mean normal stress
    `sigma_n` [Pa] (compression positive), mean shear stress `tau` [Pa] (positive resisting the
    wheel's rotation when driving forward), particle `count` per bin (0: no soil there)."""

    theta_deg: np.ndarray
    sigma_n: np.ndarray
    tau: np.ndarray
    count: np.ndarray
    particle_theta_deg: np.ndarray  # rim particles' angles [deg] …
    particle_sigma_n: np.ndarray    # … and normal stresses [Pa]


def rim_stress_profile(positions, stress, wheel_centre, wheel_radius, spacing, *,
                       bins: int = 90, shell: float = 0.75, theta_range=(-90.0, 90.0)):
    """Normal and shear stress of the soil next to the rim, binned by rim angle.

    **Arguments:**
    - `positions`: (N, 2) particle positions (x, z) [m]; `stress`: (N, 3+) (σxx, σzz, σxz, …)
      [Pa], tension positive.
    - `wheel_centre`: (x, z) [m]; `wheel_radius` [m]; `spacing`: particle spacing dx [m].
    - `shell`: particles whose centre lies within `shell`·dx outside the rim are rim particles
      (default 0.75: the first layer; the wheel contact acts below dx/2 and a lattice row
      reaches 0.71·dx from the rim at 45°; benchmarks/bench_vision.py shows 0.6–1.0).
    - `bins` equal bins over `theta_range` [deg].

    With n the outward rim normal (from the centre into the soil) and t = (cos θ, sin θ)·… the
    tangent along increasing θ, σn = −n·σ·n and τ = −t·σ·n [Pa].
    """
    positions = np.asarray(positions, dtype=float)
    stress = np.asarray(stress, dtype=float)
    rel = positions - np.asarray(wheel_centre, dtype=float)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    near = (dist >= wheel_radius - 0.5 * spacing) & (dist <= wheel_radius + shell * spacing)
    theta = np.degrees(np.arctan2(rel[:, 0], -rel[:, 1]))
    nx, nz = rel[:, 0] / np.maximum(dist, 1e-30), rel[:, 1] / np.maximum(dist, 1e-30)
    tx, tz = -nz, nx  # θ increases anticlockwise-from-below: the tangent is n rotated by +90°
    sxx, szz, sxz = stress[:, 0], stress[:, 1], stress[:, 2]
    trac_x, trac_z = sxx * nx + sxz * nz, sxz * nx + szz * nz
    sigma_n = -(trac_x * nx + trac_z * nz)
    tau = -(trac_x * tx + trac_z * tz)
    edges = np.linspace(theta_range[0], theta_range[1], bins + 1)
    index = np.clip(np.searchsorted(edges, theta[near]) - 1, 0, bins - 1)
    count = np.bincount(index, minlength=bins)
    sum_n = np.bincount(index, weights=sigma_n[near], minlength=bins)
    sum_t = np.bincount(index, weights=tau[near], minlength=bins)
    safe = np.maximum(count, 1)
    return RimProfile(0.5 * (edges[1:] + edges[:-1]), sum_n / safe, sum_t / safe, count,
                      theta[near], sigma_n[near])


def contact_angles_from_rim(profile: RimProfile, *, threshold: float = 0.02,
                            smooth_bins: int = 3, theta_m_rule: str = "peak",
                            top_band: float = 11.0 / 12.0):
    """(θf, θm, θr) [deg] from a rim stress profile.

    θf / θr: the angles of the front-most / rear-most loaded rim particles of the loaded arc,
    loaded meaning σn > `threshold`·max σn (default 2 % of the binned peak); the loaded arc is
    the contiguous run of loaded bins around the peak (empty bins do not break it). θm
    (`theta_m_rule`): "peak" (default), the peak of the rim particles' σn smoothed by a
    Gaussian kernel one bin wide; "top_band", the σn-weighted mean angle of the arc's rim
    particles with σn ≥ `top_band`·(their largest σn) — the direct counterpart of the image
    path's B (centroid of the hottest colour band; 11/12: the top one of 12 contour bands),
    steadier on a broad, flat-topped peak. The loaded arc is found on the bins smoothed by a
    moving average over `smooth_bins` non-empty bins. Returns NaNs when no bin is loaded.
    """
    if theta_m_rule not in ("peak", "top_band"):
        raise ValueError(f"theta_m_rule must be 'peak' or 'top_band', got {theta_m_rule!r}")
    if not 0.0 < top_band <= 1.0:
        raise ValueError(f"top_band must be in (0, 1], got {top_band}")
    s = np.where(profile.count > 0, profile.sigma_n, 0.0)
    if not (s > 0).any():
        return math.nan, math.nan, math.nan
    k = max(1, int(smooth_bins))
    present = (profile.count > 0).astype(float)
    window = np.ones(k)
    # moving average over the bins that hold rim particles (empty bins are not zero stress)
    smooth = (np.convolve(s * present, window, mode="same")
              / np.maximum(np.convolve(present, window, mode="same"), 1.0))
    i = int(np.argmax(smooth))
    loaded = s > threshold * s.max()
    # walk out from the peak; bins without rim particles (count 0) do not end the arc
    empty = profile.count == 0
    hi = i
    while hi + 1 < s.size and (loaded[hi + 1] or empty[hi + 1]):
        hi += 1
    lo = i
    while lo - 1 >= 0 and (loaded[lo - 1] or empty[lo - 1]):
        lo -= 1
    theta = profile.theta_deg
    width = theta[1] - theta[0]
    # θm: Gaussian-kernel (σ = one bin) mean of the rim particles' σn on a 0.05° grid: the
    # particles sit at scattered distances from the rim, a per-bin argmax jumps by a bin
    pt, ps = profile.particle_theta_deg, profile.particle_sigma_n
    grid = np.arange(theta[lo] - 0.5 * width, theta[hi] + 0.5 * width, 0.05)
    kern = np.exp(-0.5 * ((grid[:, None] - pt[None, :]) / width) ** 2)
    mean = (kern * ps).sum(axis=1) / np.maximum(kern.sum(axis=1), 1e-300)
    peak = float(grid[np.argmax(mean)]) if grid.size else float(theta[i])
    arc = ((pt >= theta[lo] - 0.5 * width) & (pt <= theta[hi] + 0.5 * width)
           & (ps > threshold * s.max()))
    if not arc.any():
        return math.nan, float(peak), math.nan
    if theta_m_rule == "top_band":
        top = arc & (ps >= top_band * ps[arc].max())
        peak = float(np.sum(pt[top] * ps[top]) / np.sum(ps[top]))
    return float(pt[arc].max()), float(peak), float(pt[arc].min())
