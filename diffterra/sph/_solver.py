"""Elasto-plastic SPH for soil in 2D plane strain, after Bui et al. (2008).

Bui, Fukagawa, Sako, Ohno (2008), "Lagrangian meshfree particles method (SPH) for large
deformation and failure flows of geomaterial using elastic–plastic soil constitutive model",
Int. J. Numer. Anal. Meth. Geomech. 32:1537–1570.

- Wendland C2 kernel, h = `h_ratio`·dx (support 2h).
- Continuity dρ_i/dt = Σ m_j v_ij·∇W_ij; momentum with the full stress tensor (tension
  positive), dv_i/dt = Σ m_j (σ_i/ρ_i² + σ_j/ρ_j² − Π_ij I + (R_i + R_j) f_ijⁿ)·∇W_ij + g.
- Monaghan artificial viscosity Π_ij; Gray–Monaghan artificial stress R (cohesive soil only).
- Jaumann stress rate, isotropic elasticity (E, ν), Drucker–Prager matched to Mohr–Coulomb in
  plane strain with a closed-form, branch-free return: tension cracking (the hydrostatic part
  moved back to the cone's apex) then stress scaling of the deviator onto the cone (ψ = 0).
- Walls: fixed dummy particles (`n_wall`, after the soil) whose stress is extrapolated from the
  soil next to them with the hydrostatic correction (Adami et al. 2012), velocity zero.
- Rigid body (wheel: circle; plate: box) by a penalty contact on the signed distance, with
  Coulomb friction capped at the sticking force; forces per unit width (plane strain).
- Symplectic Euler in `lax.scan` (velocity kicked with σⁿ; stress, density and positions
  advanced with vⁿ⁺¹); neighbour list rebuilt every `rebuild_every` steps under
  `stop_gradient`, fixed capacity, overflow reported as a flag.

State arrays are per unit width (mass [kg/m], forces [N/m]); SI units throughout.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..soil import plane_strain_drucker_prager
from ._material import SPHSoil

__all__ = ["FLAGS", "Body", "Config", "State", "advance", "build_neighbours", "describe_flags",
           "return_map", "step"]

#: Failure flags (bit → message); the run stops with the message naming the step.
FLAGS = {
    1: "neighbour list overflow (more neighbours than `capacity` or particles per cell than "
       "`cell_capacity`): raise the capacities",
    2: "non-finite values (blow-up): time step too large for the stiffness, or a contact "
       "stiffness / load too high",
    4: "particles left the domain: the soil bin walls leak or the scene is too small",
    8: "runaway velocity (faster than `v_max`): unstable contact or time step",
    16: "particles moved more than half the skin between neighbour rebuilds: lower "
        "`rebuild_every` or raise `skin`",
}


def describe_flags(flags: int) -> str:
    return "; ".join(msg for bit, msg in FLAGS.items() if flags & bit)


@dataclasses.dataclass(frozen=True)
class Config:
    """Static configuration (changing it recompiles). Lengths [m], times [s]."""

    spacing: float                     # particle spacing dx
    dt: float                          # time step
    n_soil: int
    n_wall: int
    domain: tuple[float, float, float, float]   # x_lo, x_hi, z_lo, z_hi (grid and escape)
    h_ratio: float = 1.3               # h / dx
    grad_scale: float = 1.0            # kernel-gradient renormalisation (see lattice_grad_scale)
    capacity: int = 40                 # neighbours per particle
    cell_capacity: int = 16            # particles per grid cell
    skin: float = 0.3                  # Verlet skin / dx
    rebuild_every: int = 10            # steps between neighbour rebuilds
    visc_alpha: float = 0.1            # Monaghan Π: linear (α) and quadratic (β) terms
    visc_beta: float = 0.0
    art_stress: float = 0.0            # Gray–Monaghan ε (0: off; cohesive soil 0.3)
    art_exponent: float = 2.55
    gravity: float = 9.81
    body: str = "none"                 # "none", "wheel" (circle) or "plate" (box)
    body_size: tuple[float, float] = (0.0, 0.0)   # wheel (r, 0); plate (half width, half height)
    contact_stiffness: float = 1.0     # penalty stiffness / E [-]
    friction: float = 0.4              # body–soil Coulomb friction coefficient
    stick_predictor: bool = True       # friction cap on the slip predicted with the step's
                                       # other forces (see `_contact`)
    v_max: float = 20.0                # runaway velocity [m/s]
    cap: bool = False                  # compaction cap (SPHSoil.cap_pressure > 0)

    @property
    def h(self):
        return self.h_ratio * self.spacing

    @property
    def cutoff(self):
        return 2.0 * self.h + self.skin * self.spacing

    @property
    def n(self):
        return self.n_soil + self.n_wall

    @property
    def grid(self):
        x_lo, x_hi, z_lo, z_hi = self.domain
        c = self.cutoff
        return (int(math.ceil((x_hi - x_lo) / c)) + 1, int(math.ceil((z_hi - z_lo) / c)) + 1)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Body:
    """Rigid body state and drive (traced).

    centre (2,) [m]; velocity (2,) [m/s]; omega [rad/s] (positive: rolling forward, +x);
    load [N/m] vertical load per unit width (wheel; vertical motion free), mass [kg/m],
    damping [1/s] (vertical velocity damping rate while settling, t < t_start), slip [-] and
    omega_target [rad/s] (wheel, eq. 2: v = r ω (1 − s)), rate [m/s] (plate: downward speed),
    t_start [s] (drive starts), t_ramp [s] (ω ramp), force (2,) [N/m] and moment [N·m/m] on
    the body from the soil (moment positive counter-clockwise: the torque a motor supplies to
    keep a forward ω).
    """

    centre: object
    velocity: object
    omega: object
    load: object
    mass: object
    damping: object
    slip: object
    omega_target: object
    rate: object
    t_start: object
    t_ramp: object
    force: object
    moment: object


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class State:
    """Particle state: x (N, 2) [m], v (N, 2) [m/s], sigma (N, 4) (σxx, σzz, σxz, σyy) [Pa]
    tension positive, rho (N,) [kg/m³]; soil first, then walls. nbr (N, K) neighbour indices
    (N = none), x_ref positions at the last rebuild; t [s]; flags (int, see FLAGS); body;
    p_cap (N,) [Pa] the compaction cap's current pressure (used when `Config.cap`)."""

    x: object
    v: object
    sigma: object
    rho: object
    nbr: object
    x_ref: object
    t: object
    steps: object
    flags: object
    body: Body
    p_cap: object = None


# ---------------------------------------------------------------------------------------------
# kernel


def _kernel(r2, h):
    """Wendland C2 in 2D: W(q) = 7/(4π h²) (1 − q/2)⁴ (2q + 1), q = r/h ≤ 2; and the factor F
    with ∇_i W_ij = F · x_ij (F = −35/(4π h⁴) (1 − q/2)³: no division by r)."""
    q = jnp.sqrt(jnp.maximum(r2, 0.0) + 1e-30 * h * h) / h
    t = jnp.maximum(1.0 - 0.5 * q, 0.0)
    w = 7.0 / (4.0 * math.pi * h * h) * t**4 * (2.0 * q + 1.0)
    f = -35.0 / (4.0 * math.pi * h**4) * t**3
    return w, f


def kernel_value(r, h):
    return _kernel(r * r, h)[0]


def lattice_grad_scale(h_ratio: float) -> float:
    """1 / Σ_j V_j (x_j − x_i)_x ∂_x W_ij on a square lattice (it should be 1).

    With h = 1.3 dx the Wendland C2 sum is 0.974: the SPH gradient of a linear field is 2.6 %
    short, so a column at rest settles at a vertical stress 2.7 % above ρ g depth. Scaling
    ∇W by this constant makes the bulk gradient exact on the lattice and keeps the pairwise
    antisymmetry (momentum conservation) that a per-particle correction matrix would break.
    """
    k = int(math.ceil(2 * h_ratio)) + 1
    g = np.arange(-k, k + 1, dtype=float)
    gx, gz = np.meshgrid(g, g, indexing="ij")
    q = np.sqrt(gx * gx + gz * gz) / h_ratio
    f = -35.0 / (4.0 * math.pi * h_ratio**4) * np.maximum(1.0 - 0.5 * q, 0.0) ** 3
    return float(1.0 / np.sum(gx * gx * (-f)))


# ---------------------------------------------------------------------------------------------
# neighbours


def build_neighbours(x, cfg: Config):
    """Neighbour indices (N, K) within `cfg.cutoff` (N = none) and an overflow flag.

    Cell list on a fixed grid over `cfg.domain` (cells of size cutoff): particles sorted by
    cell, each particle scans the 3×3 block of cells, up to `cell_capacity` particles each.
    """
    x = jax.lax.stop_gradient(x)
    n = x.shape[0]
    nx, nz = cfg.grid
    x_lo, _, z_lo, _ = cfg.domain
    c = cfg.cutoff
    ci = jnp.clip(jnp.floor((x[:, 0] - x_lo) / c).astype(jnp.int32), 0, nx - 1)
    cj = jnp.clip(jnp.floor((x[:, 1] - z_lo) / c).astype(jnp.int32), 0, nz - 1)
    cell = ci * nz + cj
    order = jnp.argsort(cell)
    sorted_cell = cell[order]
    ids = jnp.arange(nx * nz)
    start = jnp.searchsorted(sorted_cell, ids, side="left")
    in_cell = jnp.searchsorted(sorted_cell, ids, side="right") - start
    di, dj = jnp.meshgrid(jnp.arange(-1, 2), jnp.arange(-1, 2), indexing="ij")
    ni = ci[:, None] + di.ravel()[None]
    nj = cj[:, None] + dj.ravel()[None]
    inside = (ni >= 0) & (ni < nx) & (nj >= 0) & (nj < nz)
    ncell = jnp.where(inside, ni * nz + nj, 0)
    slot = jnp.arange(cfg.cell_capacity)
    cand_pos = start[ncell][..., None] + slot                          # (N, 9, S)
    cand_ok = inside[..., None] & (slot < in_cell[ncell][..., None])
    cand = jnp.where(cand_ok, order[jnp.clip(cand_pos, 0, n - 1)], n).reshape(n, -1)
    cx = _pad(x[:, 0], 1e9)[cand] - x[:, 0:1]
    cz = _pad(x[:, 1], 1e9)[cand] - x[:, 1:2]
    d2 = cx * cx + cz * cz
    ok = (cand < n) & (cand != jnp.arange(n)[:, None]) & (d2 <= c * c)
    # compact each row: column k takes the candidate where the running count of valid ones
    # reaches k + 1. The count is a scan over the candidate columns and the column is found
    # by binary search, both in a (candidates, N) layout: `jnp.cumsum` along a row (XLA:
    # a window reduction, quadratic in the row length) and a scatter cost twice as much
    # (benchmarks/bench_neighbours.py); the lists are the same, neighbours in candidate order.
    count = _running_count(ok.T)                                       # (C, N)
    col = _first_reaching(count, cfg.capacity)                         # (K, N)
    nbr = jnp.take_along_axis(_pad(cand.T, n), col, axis=0).T
    overflow = (count[-1].max() > cfg.capacity) | (in_cell.max() > cfg.cell_capacity)
    return nbr.astype(jnp.int32), overflow


def _running_count(ok_t):
    """Running count of the True entries down the columns of `ok_t` (C, N) → int32 (C, N)."""
    def add(total, column):
        total = total + column.astype(jnp.int32)
        return total, total
    return jax.lax.scan(add, jnp.zeros(ok_t.shape[1], jnp.int32), ok_t)[1]


def _first_reaching(count, k_max):
    """For k = 1 … k_max, the first row where each column of the non-decreasing `count`
    (C, N) reaches k (C where it never does): a binary search, (k_max, N) int32."""
    c, n = count.shape
    flat = count.reshape(-1)
    target = jnp.arange(1, k_max + 1, dtype=jnp.int32)[:, None]
    column = jnp.arange(n, dtype=jnp.int32)[None]
    lo = jnp.zeros((k_max, n), jnp.int32)
    hi = jnp.full((k_max, n), c, jnp.int32)

    def halve(_, bounds):
        lo, hi = bounds
        mid = (lo + hi) // 2
        below = (flat[jnp.minimum(mid, c - 1) * n + column] < target) & (mid < hi)
        return jnp.where(below, mid + 1, lo), jnp.where(below, hi, mid)

    return jax.lax.fori_loop(0, int(math.ceil(math.log2(c + 1))), halve, (lo, hi))[0]


# ---------------------------------------------------------------------------------------------
# constitutive model


def _safe_sqrt(x):
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def return_map(sigma, alpha_phi, k_c):
    """Drucker–Prager return (Bui et al. 2008), closed form and branch-free.

    `sigma` (..., 4) = (σxx, σzz, σxz, σyy) [Pa], tension positive. Tension cracking: where
    α_φ I1 > k_c (beyond the apex) the hydrostatic part is moved back to I1 = k_c/α_φ. Stress
    scaling: where √J2 > k_c − α_φ I1, the deviator is scaled by (k_c − α_φ I1)/√J2.
    """
    sxx, szz, sxz, syy = (sigma[..., k] for k in range(4))
    i1 = sxx + szz + syy
    has_apex = alpha_phi > 0
    apex = jnp.where(has_apex, k_c / jnp.where(has_apex, alpha_phi, 1.0), jnp.inf)
    shift = jnp.where(i1 > apex, (i1 - apex) / 3.0, 0.0)
    sxx, szz, syy = sxx - shift, szz - shift, syy - shift
    i1 = i1 - 3.0 * shift
    p = i1 / 3.0
    dxx, dzz, dyy = sxx - p, szz - p, syy - p
    j2 = 0.5 * (dxx**2 + dzz**2 + dyy**2) + sxz**2
    sq = _safe_sqrt(j2)
    limit = jnp.maximum(k_c - alpha_phi * i1, 0.0)
    over = sq > limit
    scale = jnp.where(over, limit / jnp.where(over, sq, 1.0), 1.0)
    return jnp.stack([p + scale * dxx, p + scale * dzz, scale * sxz, p + scale * dyy], axis=-1)


def cap_return(sigma, p_cap, bulk, compression_index):
    """Compaction cap p ≤ p_c (p = −I1/3, compression positive), with volumetric hardening.

    Where the trial pressure exceeds the cap, the hydrostatic part returns to p_c (the
    deviator is kept; the cone return follows), the difference is plastic compaction
    Δεv_p = (p − p_c)/K, and the cap hardens as p_c ← p_c · exp(Δεv_p / λ*) (explicit: the
    hardened cap applies from the next step). Returns (sigma, p_cap). Closed form and
    branch-free; the identity where p ≤ p_c.
    """
    i1 = sigma[..., 0] + sigma[..., 1] + sigma[..., 3]
    p = -i1 / 3.0
    excess = jnp.maximum(p - p_cap, 0.0)
    shift = jnp.stack([excess, excess, jnp.zeros_like(excess), excess], axis=-1)
    hardening = jnp.exp(excess / (bulk * compression_index))
    return sigma + shift, p_cap * hardening


def _positive_part(sxx, szz, sxz):
    """In-plane positive part Σ max(λ, 0) e⊗e of the 2×2 symmetric tensor (xx, zz, xz)."""
    mean, half = 0.5 * (sxx + szz), 0.5 * (sxx - szz)
    rad = _safe_sqrt(half * half + sxz * sxz)
    l1, l2 = mean + rad, mean - rad
    mixed = (l1 > 0) & (l2 < 0)
    denom = jnp.where(mixed, l1 - l2, 1.0)
    # e1 e1ᵀ = (σ − λ2 I)/(λ1 − λ2) where the signs are mixed
    pxx = jnp.where(l2 >= 0, sxx, jnp.where(mixed, l1 * (sxx - l2) / denom, 0.0))
    pzz = jnp.where(l2 >= 0, szz, jnp.where(mixed, l1 * (szz - l2) / denom, 0.0))
    pxz = jnp.where(l2 >= 0, sxz, jnp.where(mixed, l1 * sxz / denom, 0.0))
    return pxx, pzz, pxz


# ---------------------------------------------------------------------------------------------
# rigid body


def _body_sdf(x, body: Body, cfg: Config):
    """Signed distance [m] from the body surface and outward unit normal, per particle."""
    rel = x - body.centre
    if cfg.body == "wheel":
        r2 = jnp.sum(rel * rel, axis=-1)
        d = _safe_sqrt(r2)
        normal = rel / jnp.maximum(d, 1e-12)[:, None]
        return d - cfg.body_size[0], normal
    half = jnp.asarray(cfg.body_size, dtype=x.dtype)
    q = jnp.abs(rel) - half
    qpos = jnp.maximum(q, 0.0)
    out = _safe_sqrt(jnp.sum(qpos * qpos, axis=-1))
    inside = jnp.minimum(jnp.maximum(q[:, 0], q[:, 1]), 0.0)
    sign = jnp.where(rel >= 0, 1.0, -1.0)
    n_out = sign * qpos / jnp.maximum(out, 1e-12)[:, None]
    x_face = q[:, 0] > q[:, 1]
    n_in = jnp.stack([jnp.where(x_face, sign[:, 0], 0.0), jnp.where(x_face, 0.0, sign[:, 1])], 1)
    normal = jnp.where((out > 0)[:, None], n_out, n_in)
    return out + inside, normal


def _body_kinematics(body: Body, cfg: Config, t):
    """Prescribed horizontal velocity and ω of the body at time t (vertical handled apart)."""
    if cfg.body == "wheel":
        ramp = jnp.clip((t - body.t_start) / jnp.maximum(body.t_ramp, 1e-12), 0.0, 1.0)
        omega = ramp * body.omega_target
        vx = cfg.body_size[0] * omega * (1.0 - body.slip)    # eq. 2
        return vx, omega
    return jnp.zeros_like(body.rate), jnp.zeros_like(body.rate)


def _contact(x, v, mass, body: Body, soil: SPHSoil, cfg: Config, active, acc_other=None):
    """Penalty contact forces on the particles [N/m] (`active` ones: soil) and the resultant
    on the body. The particle surface sits dx/2 from its centre.

    Friction: Coulomb, capped at the force that stops the tangential slip within the step.
    With `cfg.stick_predictor` the slip is the one the step would leave with every other
    force applied (`acc_other` [m/s²]: stresses, gravity; plus the normal contact force), so a
    sticking particle sticks exactly (the default since solver version 2026-12-14a); without
    it, the slip at the start of the step, which lets a "sticking" particle creep at about
    |a_other|·dt and made the wheel's sinkage depend on the time step (4 % lower at CFL 0.2
    than at 0.1: benchmarks/bench_stick.py)."""
    d, normal = _body_sdf(x, body, cfg)
    pen = jnp.maximum(0.5 * cfg.spacing - d, 0.0)
    touching = (pen > 0) & active
    k = cfg.contact_stiffness * soil.E
    rel = x - body.centre
    v_point = body.velocity + body.omega * jnp.stack([rel[:, 1], -rel[:, 0]], axis=1)
    v_rel = v - v_point
    vn = jnp.sum(v_rel * normal, axis=1)
    damping = 2.0 * 0.5 * jnp.sqrt(k * mass)
    fn = jnp.where(touching, jnp.maximum(k * pen - damping * vn, 0.0), 0.0)
    if cfg.stick_predictor:
        v_pred = v_rel + cfg.dt * (acc_other + (fn / mass)[:, None] * normal)
        vt = v_pred - jnp.sum(v_pred * normal, axis=1)[:, None] * normal
    else:
        vt = v_rel - vn[:, None] * normal
    speed = _safe_sqrt(jnp.sum(vt * vt, axis=1))
    direction = vt / jnp.maximum(speed, 1e-12)[:, None]
    # Coulomb friction, capped at the force that stops the relative sliding within one step
    # (stick): an explicit regularisation (tanh(v/v0)) is stiff and makes the tangent
    # (jvp) dynamics grow exponentially; the cap keeps the per-step amplification ≤ 1
    ft_mag = jnp.minimum(cfg.friction * fn, mass * speed / cfg.dt)
    ft = -ft_mag[:, None] * direction
    f = fn[:, None] * normal + ft
    force_on_body = -jnp.sum(f, axis=0)
    # moment about the centre of the forces on the body, taken at the surface points
    lever = rel - (d[:, None] * normal)
    moment = -jnp.sum(lever[:, 0] * f[:, 1] - lever[:, 1] * f[:, 0])
    return f, force_on_body, moment


# ---------------------------------------------------------------------------------------------
# one step


def _pad(a, fill=0.0):
    return jnp.concatenate([a, jnp.full((1,) + a.shape[1:], fill, a.dtype)])


def _stress_forces(state: State, soil: SPHSoil, cfg: Config):
    """Acceleration of every particle from the stresses, viscosity and gravity (no body)
    [m/s²], the walls' extrapolated stress, and the pair terms the stress rate reuses.

    Pair quantities are (N, K) arrays, one per component (structure of arrays: an (N, K, 2)
    layout runs several times slower on CPU)."""
    ns, n = cfg.n_soil, cfg.n
    h = cfg.h
    rho0 = soil.density
    mass = rho0 * cfg.spacing**2
    grav = cfg.gravity
    x, v, sigma, rho, nbr = state.x, state.v, state.sigma, state.rho, state.nbr
    is_wall = jnp.arange(n) >= ns
    v = jnp.where(is_wall[:, None], 0.0, v)
    rho = jnp.where(is_wall, rho0, rho)
    px, pz, vx, vz = x[:, 0], x[:, 1], v[:, 0], v[:, 1]
    inv_i = 1.0 / (rho * rho)
    fields = [px, pz, rho, vx, vz, sigma[:, 0], sigma[:, 1], sigma[:, 2], sigma[:, 3]]
    if cfg.art_stress > 0:
        pxx, pzz, pxz = _positive_part(sigma[:, 0], sigma[:, 1], sigma[:, 2])
        rfac = -cfg.art_stress * inv_i
        rxx, rzz, rxz = rfac * pxx, rfac * pzz, rfac * pxz
        fields += [rxx, rzz, rxz]
    # one gather per field: separate (N, K) gathers run faster on CPU than one gather of a
    # stacked (C, N + 1) table (measured)
    fills = [1e9, 1e9, 1.0] + [0.0] * (len(fields) - 3)
    nb = [_pad(f, fill)[nbr] for f, fill in zip(fields, fills)]
    dx_ = px[:, None] - nb[0]                          # x_ij components (N, K)
    dz_ = pz[:, None] - nb[1]
    r2 = dx_ * dx_ + dz_ * dz_
    valid = nbr < n
    w, fgrad = _kernel(r2, h)
    w = jnp.where(valid, w, 0.0)
    fgrad = jnp.where(valid, fgrad, 0.0) * cfg.grad_scale
    gx, gz = fgrad * dx_, fgrad * dz_                  # ∇_i W_ij (renormalised)
    rj = nb[2]

    # walls: stress extrapolated from the soil neighbours with the hydrostatic correction
    # (Adami et al. 2012), used from the next step on (a lag of one step, dt ~ 1e-4 s)
    wb = jnp.where(nbr < ns, w, 0.0)
    wsum = jnp.sum(wb, axis=1)
    hyd = rj * grav * dz_                              # ρ_j g·(x_j − x_b), g = (0, −g)
    wall_sigma = []
    for k in range(4):
        sk = nb[5 + k] + (hyd if k != 2 else 0.0)
        ext = jnp.sum(wb * sk, axis=1) / jnp.maximum(wsum, 1e-30)
        wall_sigma.append(jnp.where(wsum > 0, ext, 0.0))
    wall_sigma = jnp.stack(wall_sigma, axis=1)

    vxij = vx[:, None] - nb[3]
    vzij = vz[:, None] - nb[4]
    # artificial viscosity (Monaghan)
    c_sound = jnp.sqrt(soil.E / rho0)
    vdotx = vxij * dx_ + vzij * dz_
    mu = h * vdotx / (r2 + 0.01 * h * h)
    rho_bar = 0.5 * (rho[:, None] + rj)
    pi = jnp.where(vdotx < 0,
                   (-cfg.visc_alpha * c_sound * mu + cfg.visc_beta * mu * mu) / rho_bar, 0.0)
    # momentum: (σ_i/ρ_i² + σ_j/ρ_j²) · ∇W (in-plane components)
    inv_j = 1.0 / (rj * rj)
    axx = (sigma[:, 0] * inv_i)[:, None] + nb[5] * inv_j - pi
    azz = (sigma[:, 1] * inv_i)[:, None] + nb[6] * inv_j - pi
    axz = (sigma[:, 2] * inv_i)[:, None] + nb[7] * inv_j
    if cfg.art_stress > 0:
        fn_ = (w / kernel_value(cfg.spacing, h)) ** cfg.art_exponent
        axx = axx + (rxx[:, None] + nb[9]) * fn_
        azz = azz + (rzz[:, None] + nb[10]) * fn_
        axz = axz + (rxz[:, None] + nb[11]) * fn_
    acc_x = mass * jnp.sum(axx * gx + axz * gz, axis=1)
    acc_z = mass * jnp.sum(axz * gx + azz * gz, axis=1) - grav
    acc = jnp.stack([acc_x, acc_z], axis=1)
    return acc, wall_sigma, (v, rho, valid, gx, gz, rj)


def step(state: State, soil: SPHSoil, cfg: Config) -> State:
    """One symplectic-Euler step of the soil, the walls' stress and the rigid body."""
    ns, n = cfg.n_soil, cfg.n
    dt = cfg.dt
    rho0 = soil.density
    mass = rho0 * cfg.spacing**2
    dp = plane_strain_drucker_prager(soil.c, soil.phi, flow="non-dilatant")
    x, sigma, nbr = state.x, state.sigma, state.nbr
    is_wall = jnp.arange(n) >= ns
    soil_mask = ~is_wall
    acc, wall_sigma, (v, rho, valid, gx, gz, rj) = _stress_forces(state, soil, cfg)

    body = state.body
    if cfg.body != "none":
        f_contact, force, moment = _contact(x, v, mass, body, soil, cfg, ~is_wall, acc)
        acc = acc + f_contact / mass
    new_v = v + dt * acc
    new_v = jnp.where(soil_mask[:, None], new_v, 0.0)
    # continuity and stress rate from the *updated* velocity (symplectic Euler for the
    # velocity–stress pair: with the old velocity the elastic waves grow every step)
    nvx, nvz = new_v[:, 0], new_v[:, 1]
    dvx = jnp.where(valid, _pad(nvx)[nbr] - nvx[:, None], 0.0)   # v_j − v_i
    dvz = jnp.where(valid, _pad(nvz)[nbr] - nvz[:, None], 0.0)
    drho = -mass * jnp.sum(dvx * gx + dvz * gz, axis=1)
    # velocity gradient L_ab = ∂v_a/∂x_b = Σ (m/ρ_j)(v_j − v_i)_a ∇W_b
    vgx, vgz = (mass / rj) * gx, (mass / rj) * gz
    l_xx, l_xz = jnp.sum(dvx * vgx, axis=1), jnp.sum(dvx * vgz, axis=1)
    l_zx, l_zz = jnp.sum(dvz * vgx, axis=1), jnp.sum(dvz * vgz, axis=1)
    # stress rate: Jaumann + elastic
    young, nu = soil.E, soil.poisson
    shear = young / (2.0 * (1.0 + nu))
    bulk = young / (3.0 * (1.0 - 2.0 * nu))
    exx, ezz = l_xx, l_zz
    exz = 0.5 * (l_xz + l_zx)
    wxz = 0.5 * (l_xz - l_zx)
    tr = exx + ezz
    lam = bulk - 2.0 * shear / 3.0
    sxx, szz, sxz, syy = (sigma[:, k] for k in range(4))
    rate = jnp.stack([
        2 * shear * exx + lam * tr + 2 * sxz * wxz,
        2 * shear * ezz + lam * tr - 2 * sxz * wxz,
        2 * shear * exz + wxz * (szz - sxx),
        lam * tr,
    ], axis=1)
    trial = sigma + dt * rate
    p_cap = state.p_cap
    if cfg.cap:
        trial, p_cap = cap_return(trial, state.p_cap, bulk, soil.compression_index)
    new_sigma = return_map(trial, dp.alpha_phi, dp.k_c)
    new_sigma = jnp.where(soil_mask[:, None], new_sigma, wall_sigma)
    new_x = jnp.where(soil_mask[:, None], x + dt * new_v, x)
    new_rho = jnp.where(soil_mask, rho + dt * drho, rho0)

    t = state.t + dt
    if cfg.body == "wheel":
        vx_b, omega = _body_kinematics(body, cfg, t)
        # vertical damping only while the wheel settles (t < t_start): afterwards the wheel
        # is free under its load W (a dashpot would carry part of W while the wheel sinks)
        damping = jnp.where(t < body.t_start, body.damping, 0.0)
        az = (force[1] - body.load) / body.mass - damping * body.velocity[1]
        vz_b = body.velocity[1] + dt * az
        new_body = dataclasses.replace(
            body, velocity=jnp.stack([vx_b, vz_b]), omega=omega,
            centre=body.centre + dt * jnp.stack([vx_b, vz_b]), force=force, moment=moment)
    elif cfg.body == "plate":
        vz_b = jnp.where(t >= body.t_start, -body.rate, 0.0)
        vel = jnp.stack([jnp.zeros_like(vz_b), vz_b])
        new_body = dataclasses.replace(body, velocity=vel, centre=body.centre + dt * vel,
                                       force=force, moment=moment)
    else:
        new_body = body

    x_lo, x_hi, z_lo, z_hi = cfg.domain
    flags = state.flags
    finite = jnp.all(jnp.isfinite(new_x)) & jnp.all(jnp.isfinite(new_sigma)) & jnp.all(
        jnp.isfinite(new_v))
    flags = flags | jnp.where(finite, 0, 2)
    out = ((new_x[:, 0] < x_lo) | (new_x[:, 0] > x_hi) | (new_x[:, 1] < z_lo)
           | (new_x[:, 1] > z_hi))
    flags = flags | jnp.where(jnp.any(out), 4, 0)
    vmax = jnp.max(jnp.sum(new_v * new_v, axis=1))
    flags = flags | jnp.where(vmax > cfg.v_max**2, 8, 0)
    moved = jnp.max(jnp.sum((jax.lax.stop_gradient(new_x) - state.x_ref) ** 2, axis=1))
    flags = flags | jnp.where(moved > (0.5 * cfg.skin * cfg.spacing) ** 2, 16, 0)
    return dataclasses.replace(state, x=new_x, v=new_v, sigma=new_sigma, rho=new_rho, t=t,
                               steps=state.steps + 1, flags=flags, body=new_body, p_cap=p_cap)


def _rebuild(state: State, cfg: Config) -> State:
    nbr, overflow = build_neighbours(state.x, cfg)
    return dataclasses.replace(state, nbr=nbr, x_ref=jax.lax.stop_gradient(state.x),
                               flags=state.flags | jnp.where(overflow, 1, 0))


@functools.partial(jax.jit, static_argnames=("cfg", "n_steps", "checkpoint"))
def advance(state: State, soil: SPHSoil, cfg: Config, n_steps: int, checkpoint: bool = True):
    """`n_steps` steps (a multiple of `cfg.rebuild_every`), neighbour list rebuilt every
    `cfg.rebuild_every` steps. Each step is wrapped in `jax.checkpoint` (reverse mode stores
    only the chunk boundaries' states)."""
    if n_steps % cfg.rebuild_every:
        raise ValueError(f"n_steps={n_steps} must be a multiple of rebuild_every="
                         f"{cfg.rebuild_every}")
    one = functools.partial(step, soil=soil, cfg=cfg)
    if checkpoint:
        one = jax.checkpoint(one)

    def chunk(s, _):
        s = _rebuild(s, cfg)
        s = jax.lax.fori_loop(0, cfg.rebuild_every, lambda i, s: one(s), s)
        return s, None

    state, _ = jax.lax.scan(chunk, state, None, length=n_steps // cfg.rebuild_every)
    return state
