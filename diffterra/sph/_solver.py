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
- 3D (`Config.dim = 3`): the same scheme with 6 stress components and the paper's Abaqus cone;
  optionally a free-slip symmetry plane y = 0 (`Config.symmetry`: mirror images of all
  particles join the neighbour sums; the wheel's forces are those of the whole wheel) and
  free-slip side walls y = const (`Config.slip_walls`: mirror images across each, in place
  of dummy wall particles, which hold the soil's shear stress).
- Symplectic Euler in `lax.scan` (velocity kicked with σⁿ; stress, density and positions
  advanced with vⁿ⁺¹); neighbour list rebuilt every `rebuild_every` steps under
  `stop_gradient`, fixed capacity, overflow reported as a flag.

State arrays are per unit width (mass [kg/m], forces [N/m]); SI units throughout.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._status import Status
from ..soil import plane_strain_drucker_prager
from ._material import SPHSoil

__all__ = ["FLAGS", "Body", "Config", "NoBody", "RigidWheel", "State", "StripPlate", "advance",
           "build_neighbours", "cone_measures", "cone_of", "describe_flags", "return_map",
           "return_map_3d", "step"]

#: Failure flags (bit → message); the run stops with the message naming the step.
FLAGS = {
    1: "neighbour list overflow (more neighbours than `capacity` or particles in a run of "
       "three cells than `cell_capacity`): raise the capacities",
    2: "non-finite values (blow-up): time step too large for the stiffness, or a contact "
       "stiffness / load too high",
    4: "particles left the domain: the soil bin walls leak or the scene is too small",
    8: "runaway velocity (faster than `v_max`): unstable contact or time step",
    16: "particles moved more than half the skin between neighbour rebuilds: lower "
        "`rebuild_every` or raise `skin`",
}


#: the `diffterra.Status` member of each failure flag
FLAG_STATUS = {1: Status.NEIGHBOUR_OVERFLOW, 2: Status.NON_FINITE, 4: Status.LEFT_DOMAIN,
               8: Status.RUNAWAY_VELOCITY, 16: Status.SKIN_EXCEEDED}


def describe_flags(flags: int) -> str:
    return "; ".join(msg for bit, msg in FLAGS.items() if flags & bit)


def flag_statuses(flags: int) -> tuple:
    """The `diffterra.Status` members of the failure flags set in `flags`."""
    return tuple(status for bit, status in FLAG_STATUS.items() if flags & bit)


@dataclasses.dataclass(frozen=True)
class NoBody:
    """No rigid body in the scene (soil and walls only)."""


@dataclasses.dataclass(frozen=True)
class RigidWheel:
    """A rigid wheel: `radius` [m]; in 3D a cylinder with flat sides (axis y, sharp tread
    edge) of `half_width` [m] either side of its mid-plane. Its horizontal speed and ω are
    prescribed (eq. 2, ramped), its vertical motion free under its load."""

    radius: float
    half_width: float = 0.0


@dataclasses.dataclass(frozen=True)
class StripPlate:
    """A rigid strip plate (2D): `half_width`, `half_height` [m]; pushed down at a constant
    rate."""

    half_width: float
    half_height: float


#: the kernel's default smoothing length h / dx (`Config.h_ratio`)
H_RATIO = 1.3


@dataclasses.dataclass(frozen=True)
class Config:
    """Static configuration (changing it recompiles). Lengths [m], times [s]."""

    spacing: float                     # particle spacing dx
    dt: float                          # time step
    n_soil: int
    n_wall: int
    domain: tuple[float, float, float, float]   # x_lo, x_hi, z_lo, z_hi (grid and escape)
    h_ratio: float = H_RATIO           # h / dx
    grad_scale: float = 1.0            # kernel-gradient renormalisation (see lattice_grad_scale)
    capacity: int = 40                 # neighbours per particle
    wall_capacity: int = 0             # 3D: the wall rows list their soil neighbours only,
                                       # in the first `wall_capacity` columns (all a wall's
                                       # stress extrapolation reads; `sph.wall_capacity`);
                                       # 0: as the soil rows
    cell_capacity: int = 48            # particles per run of three grid cells (vertical)
    skin: float = 0.3                  # Verlet skin / dx
    rebuild_every: int = 10            # steps between neighbour rebuilds (with
                                       # `adaptive_rebuild`: between checks)
    neighbour_block: int = 384         # 3D: query particles per block of the neighbour search
                                       # (`build_neighbours`; 0: all at once; the same lists,
                                       # the grid scene's step 1.19x faster,
                                       # benchmarks/results/sph3d_blocks_nbr.md)
    row_block: int = 512               # 3D: rows per block of the passes over the neighbour
                                       # lists (`_map_rows`; 0: all rows at once; 512 ran
                                       # the grid's scene 1.73x faster than 0,
                                       # benchmarks/results/sph3d_blocks.md)
    adaptive_rebuild: bool = False     # rebuild at a check only when the list could go stale
                                       # before the next (`_rebuild_if_stale`); `run_batch`
                                       # keeps the fixed schedule
    visc_alpha: float = 0.1            # Monaghan Π: linear (α) and quadratic (β) terms
    visc_beta: float = 0.0
    art_stress: float = 0.0            # Gray–Monaghan ε (0: off; cohesive soil 0.3)
    art_exponent: float = 2.55
    gravity: float = 9.81
    body: NoBody | RigidWheel | StripPlate = NoBody()   # the rigid body's shape (static)
    contact_stiffness: float = 1.0     # penalty stiffness / (E dx^(dim-2)) [-] (see `_contact`)
    friction: float = 0.4              # body–soil Coulomb friction coefficient
    stick_predictor: bool = True       # friction cap on the slip predicted with the step's
                                       # other forces (see `_contact`)
    v_max: float = 20.0                # runaway velocity [m/s]
    cap: bool = False                  # compaction cap (SPHSoil.cap_pressure > 0)
    dim: int = 2                       # 2: plane strain (x, z); 3: (x, y, z), z vertical
    symmetry: bool = False             # 3D: free-slip symmetry plane y = 0 (the particles
                                       # have y ≥ 0; their mirror images join every sum)
    slip_walls: tuple[float, ...] = ()  # 3D: free-slip side walls y = p [m], p ≠ 0 (the soil
                                       # on the side of y = 0; mirror images across each
                                       # join every sum)

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"Config.dim must be 2 or 3, got {self.dim}")
        if len(self.domain) != 2 * self.dim:
            raise ValueError(f"Config.domain needs {2 * self.dim} bounds (lo, hi per axis) in "
                             f"{self.dim}D, got {len(self.domain)}")
        if self.dim == 3 and (isinstance(self.body, StripPlate) or self.cap
                              or self.art_stress > 0):
            raise ValueError("the 3D solver has no plate, compaction cap or artificial stress "
                             "yet: body NoBody() or RigidWheel, cap=False, art_stress=0")
        if self.symmetry and self.dim != 3:
            raise ValueError("the symmetry plane y = 0 is a 3D boundary (Config.dim = 3)")
        if self.slip_walls and (self.dim != 3 or any(p == 0 for p in self.slip_walls)):
            raise ValueError("slip walls are 3D side walls y = p with p ≠ 0 (the plane y = 0 "
                             f"is Config.symmetry), got {self.slip_walls} in {self.dim}D")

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
    def mirrors(self) -> tuple[float, ...]:
        """The free-slip planes y = p [m] whose mirror images of the particles join the
        sums: the symmetry plane (0) first, then the slip walls."""
        return ((0.0,) if self.symmetry else ()) + tuple(float(p) for p in self.slip_walls)

    @property
    def n_table(self):
        """Rows of the neighbour tables (`_table`): the particles, then their mirror images
        across each plane of `mirrors`; a neighbour index equal to it means none."""
        return self.n * (1 + len(self.mirrors))

    @property
    def grid(self):
        """Cells per axis of the neighbour grid (cells of size `cutoff` over `domain`)."""
        c = self.cutoff
        return tuple(int(math.ceil((self.domain[2 * a + 1] - self.domain[2 * a]) / c)) + 1
                     for a in range(self.dim))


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
    keep a forward ω); impulse (2,) [N·s/m] and angular_impulse [N·m·s/m]: their time
    integrals since the rollout's frame began (`run` zeroes them at each frame and records
    impulse / frame duration: the frame's mean force, free of the step-to-step scatter of
    the contact). In 3D the vectors are (3,) and the values the whole body's (N, N·m, N·s).
    """

    centre: jax.Array
    velocity: jax.Array
    omega: jax.Array
    load: jax.Array
    mass: jax.Array
    damping: jax.Array
    slip: jax.Array
    omega_target: jax.Array
    rate: jax.Array
    t_start: jax.Array
    t_ramp: jax.Array
    force: jax.Array
    moment: jax.Array
    impulse: jax.Array
    angular_impulse: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class State:
    """Particle state: x (N, 2) [m], v (N, 2) [m/s], sigma (N, 4) (σxx, σzz, σxz, σyy) [Pa]
    tension positive, rho (N,) [kg/m³]; soil first, then walls. nbr (N, K) neighbour indices
    (N = none), x_ref positions at the last rebuild; t [s]; flags (int, see FLAGS); body;
    p_cap (N,) [Pa] the compaction cap's current pressure (used when `Config.cap`)."""

    x: jax.Array
    v: jax.Array
    sigma: jax.Array
    rho: jax.Array
    nbr: jax.Array
    x_ref: jax.Array
    t: jax.Array
    steps: jax.Array
    flags: jax.Array
    body: Body
    p_cap: jax.Array | None = None


# ---------------------------------------------------------------------------------------------
# kernel


def _kernel_constants(h, dim):
    """(value, gradient-factor) constants of Wendland C2: 7/(4π h²), −35/(4π h⁴) in 2D;
    21/(16π h³), −105/(16π h⁵) in 3D (normalised: ∫ W dV = 1)."""
    if dim == 2:
        return 7.0 / (4.0 * math.pi * h * h), -35.0 / (4.0 * math.pi * h**4)
    return 21.0 / (16.0 * math.pi * h**3), -105.0 / (16.0 * math.pi * h**5)


def _kernel(r2, h, dim=2):
    """Wendland C2: W(q) = C (1 − q/2)⁴ (2q + 1), q = r/h ≤ 2 (C: `_kernel_constants`); and
    the factor F with ∇_i W_ij = F · x_ij (F = C_F (1 − q/2)³: no division by r)."""
    q = jnp.sqrt(jnp.maximum(r2, 0.0) + 1e-30 * h * h) / h
    t = jnp.maximum(1.0 - 0.5 * q, 0.0)
    cw, cf = _kernel_constants(h, dim)
    w = cw * t**4 * (2.0 * q + 1.0)
    f = cf * t**3
    return w, f


def kernel_value(r, h, dim=2):
    return _kernel(r * r, h, dim)[0]


def lattice_grad_scale(h_ratio: float, dim: int = 2) -> float:
    """1 / Σ_j V_j (x_j − x_i)_x ∂_x W_ij on a square (cubic) lattice (it should be 1).

    With h = 1.3 dx the 2D Wendland C2 sum is 0.974: the SPH gradient of a linear field is
    2.6 % short, so a column at rest settles at a vertical stress 2.7 % above ρ g depth.
    Scaling ∇W by this constant makes the bulk gradient exact on the lattice and keeps the
    pairwise antisymmetry (momentum conservation) that a per-particle correction matrix
    would break.
    """
    k = int(math.ceil(2 * h_ratio)) + 1
    g = np.arange(-k, k + 1, dtype=float)
    axes = np.meshgrid(*([g] * dim), indexing="ij")
    q = np.sqrt(sum(a * a for a in axes)) / h_ratio
    f = _kernel_constants(h_ratio, dim)[1] * np.maximum(1.0 - 0.5 * q, 0.0) ** 3
    return float(1.0 / np.sum(axes[0] * axes[0] * (-f)))


# ---------------------------------------------------------------------------------------------
# neighbours


def build_neighbours(x, cfg: Config):
    """Neighbour indices (N, K) within `cfg.cutoff` (`cfg.n_table` = none) and an overflow
    flag.

    Cell list on a fixed grid over `cfg.domain` (cells of size cutoff, row-major with the
    vertical axis fastest): particles sorted by cell; each particle scans the 3 (3D: 3×3)
    columns of cells around its own, each column's three cells along the vertical axis being
    one contiguous run of the sorted particles (up to `cell_capacity` of them). With
    `cfg.mirrors` the candidates include the mirror images (x, 2p − y, z) of all particles
    across each plane y = p, as indices kN … (k + 1)N − 1 for the k-th plane; images outside
    the domain's y range are left out (the range covers those within the cutoff of a plane).
    Neighbours come in the order of the sorted candidates. With `cfg.wall_capacity` (3D) the
    wall rows list the soil candidates only (and their images), at most `wall_capacity`.
    """
    x = jax.lax.stop_gradient(x)
    nq = x.shape[0]                        # the particles whose neighbours are listed
    if cfg.mirrors:
        flip = jnp.array([1.0, -1.0, 1.0], x.dtype)
        x = jnp.concatenate([x] + [x * flip + jnp.array([0.0, 2.0 * p, 0.0], x.dtype)
                                   for p in cfg.mirrors])
    n = x.shape[0]
    dims = cfg.grid
    c = cfg.cutoff
    ci = [jnp.clip(jnp.floor((x[:, a] - cfg.domain[2 * a]) / c).astype(jnp.int32), 0, m - 1)
          for a, m in enumerate(dims)]

    def flat(idx):  # row-major cell number
        out = idx[0]
        for a in range(1, len(dims)):
            out = out * dims[a] + idx[a]
        return out

    cell = flat(ci)
    if cfg.mirrors:   # images beyond the domain: one cell past the grid's, never scanned
        far = (jnp.arange(n) >= nq) & ((x[:, 1] < cfg.domain[2]) | (x[:, 1] > cfg.domain[3]))
        cell = jnp.where(far, math.prod(dims), cell)
    order = jnp.argsort(cell)
    sorted_cell = cell[order]
    ids = jnp.arange(math.prod(dims))
    start = jnp.searchsorted(sorted_cell, ids, side="left")
    end = jnp.searchsorted(sorted_cell, ids, side="right")
    rank = jnp.zeros(n, jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))
    x_sorted = [x[order, a] for a in range(len(dims))]
    walls_soil_only = cfg.dim == 3 and cfg.wall_capacity > 0
    soil_sorted = (order % nq) < cfg.n_soil        # the sorted candidates that are soil
    # runs: for each offset of the leading axes, the cells z − 1 … z + 1 (clipped to the grid)
    lead = np.array(list(itertools.product(range(-1, 2), repeat=len(dims) - 1)))  # (R, d−1)
    top = dims[-1] - 1
    width = cfg.cell_capacity
    slot = jnp.arange(width)[None, :, None]

    def rows(q):
        """The lists of the query particles `q` (a slice or indices): (B, K), their valid
        candidate counts (B,) and their longest run (B,)."""
        zq = ci[-1][q]
        b = zq.shape[0]
        idx = [ci[a][q][None] + lead[:, a][:, None] for a in range(len(dims) - 1)]  # (R, B)
        inside = functools.reduce(jnp.logical_and,
                                  [(i >= 0) & (i < m) for i, m in zip(idx, dims[:-1])])
        column = jnp.where(inside, flat(idx + [jnp.zeros_like(idx[0])]), 0)
        run_start = start[column + jnp.clip(zq - 1, 0, top)[None]]
        run_len = jnp.where(inside, end[column + jnp.clip(zq + 1, 0, top)[None]] - run_start,
                            0)
        # candidates as positions in the sorted order (C = R·cell_capacity, B): the
        # distances read the sorted coordinates (contiguous runs), the indices are looked up
        # at the end
        pos = jnp.clip(run_start[:, None] + slot, 0, n - 1).reshape(-1, b)
        ok = (slot < run_len[:, None]).reshape(-1, b)
        d2 = None
        for a in range(len(dims)):
            ca = x_sorted[a][pos] - x[q, a][None]
            d2 = ca * ca if d2 is None else d2 + ca * ca
        ok = ok & (pos != rank[q][None]) & (d2 <= c * c)
        if walls_soil_only:
            query = jnp.arange(nq)[q]
            ok = ok & ((query < cfg.n_soil)[None] | soil_sorted[pos])
        # compact each row: entry k takes the candidate where the running count of valid
        # ones reaches k + 1. The count is a scan over the candidates and the position is
        # found by binary search, both in the (candidates, B) layout: `jnp.cumsum` along a
        # row (XLA: a window reduction, quadratic in the row length) and a scatter cost
        # twice as much (benchmarks/studies/bench_neighbours.py).
        count = _running_count(ok)                                     # (C, B)
        col = _first_reaching(count, cfg.capacity)                     # (K, B); C: none
        found = col < pos.shape[0]
        col = jnp.where(found, col, 0)
        chosen = jnp.take_along_axis(run_start, col // width, axis=0) + col % width
        nbr = jnp.where(found, order[jnp.clip(chosen, 0, n - 1)], n).T
        return nbr, count[-1], run_len.max(axis=0)

    # 3D: in blocks of query particles (`Config.neighbour_block`), whose (candidates, B)
    # arrays stay in cache; the lists are the same bit for bit
    nbr, counts, longest = _map_rows(rows, nq, cfg.neighbour_block if cfg.dim == 3 else 0)
    overflow = (counts.max() > cfg.capacity) | (longest.max() > cfg.cell_capacity)
    if walls_soil_only:
        overflow = overflow | (counts[cfg.n_soil:].max(initial=0) > cfg.wall_capacity)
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


def cone_measures(sigma, flow_stress_ratio):
    """(p, q, t) [Pa] of 3D stresses `sigma` (..., 6) = (σxx, σyy, σzz, σxy, σxz, σyz),
    tension positive: pressure p = −I1/3 (compression positive), Mises q = √(3 J2), and the
    deviatoric measure of Abaqus' linear Drucker–Prager cone (paper eq. 18),
    t = ½ q [1 + 1/Kt − (1 − 1/Kt)(r/q)³], (r/q)³ = 27 J3 / (2 q³): t = q in triaxial
    compression, q/Kt in triaxial extension. Finite (t = q = 0) at a hydrostatic stress."""
    sxx, syy, szz, sxy, sxz, syz = (sigma[..., k] for k in range(6))
    p = -(sxx + syy + szz) / 3.0
    dxx, dyy, dzz = sxx + p, syy + p, szz + p
    j2 = 0.5 * (dxx**2 + dyy**2 + dzz**2) + sxy**2 + sxz**2 + syz**2
    j3 = (dxx * (dyy * dzz - syz**2) - sxy * (sxy * dzz - syz * sxz)
          + sxz * (sxy * syz - dyy * sxz))
    q = _safe_sqrt(3.0 * j2)
    sheared = q > 0
    q_safe = jnp.where(sheared, q, 1.0)
    ratio3 = jnp.where(sheared, jnp.clip(13.5 * j3 / q_safe**3, -1.0, 1.0), 0.0)
    k = flow_stress_ratio
    t = 0.5 * q * (1.0 + 1.0 / k - (1.0 - 1.0 / k) * ratio3)
    return p, q, t


def return_map_3d(sigma, beta, flow_stress_ratio, yield_stress):
    """Return onto the paper's linear Drucker–Prager cone in 3D (Table 2's β, Kt, σ0; ψ = 0),
    closed form and branch-free, the 3D counterpart of `return_map`.

    `sigma` (..., 6) = (σxx, σyy, σzz, σxy, σxz, σyz) [Pa], tension positive. Yield:
    F = t − p tan β − d ≤ 0 with d = (1 − tan β/3) σ0 (σ0 given in uniaxial compression,
    eq. 20). Tension cracking: beyond the apex (p < −d / tan β) the pressure moves back to the
    apex. Stress scaling: where t > p tan β + d, the deviator is scaled by (p tan β + d)/t.
    Since t is homogeneous of degree one in the deviator at a fixed Lode angle, the scaled
    stress lies on the cone exactly, also for Kt ≠ 1 (the cone's cross-section is then
    rounded-triangular: the return keeps the Lode angle, a radial return in the deviatoric
    plane, as the 2D `return_map` does on its circular cone; with ψ = 0 the plastic flow is
    deviatoric). Kt ≥ 0.778 keeps the surface convex (Abaqus' bound).
    """
    tan_b = jnp.tan(beta)
    d = (1.0 - tan_b / 3.0) * yield_stress
    p, _, t = cone_measures(sigma, flow_stress_ratio)
    has_apex = tan_b > 0
    apex = jnp.where(has_apex, -d / jnp.where(has_apex, tan_b, 1.0), -jnp.inf)
    p_new = jnp.maximum(p, apex)
    eye = jnp.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0], sigma.dtype)
    deviator = sigma + p[..., None] * eye
    limit = jnp.maximum(p_new * tan_b + d, 0.0)
    over = t > limit
    scale = jnp.where(over, limit / jnp.where(over, t, 1.0), 1.0)
    return scale[..., None] * deviator - p_new[..., None] * eye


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


def _wheel_sdf_3d(rel, radius, half_width):
    """Signed distance [m] and outward normal of a cylinder with flat sides (axis y, radius r,
    width 2·half_width: the tread's edge is sharp) at offsets `rel` (N, 3) from its centre."""
    radial = _safe_sqrt(rel[:, 0] ** 2 + rel[:, 2] ** 2)
    d_r = radial - radius
    d_a = jnp.abs(rel[:, 1]) - half_width
    n_r = jnp.stack([rel[:, 0], jnp.zeros_like(radial), rel[:, 2]], 1) / jnp.maximum(
        radial, 1e-12)[:, None]
    n_a = jnp.stack([jnp.zeros_like(radial), jnp.where(rel[:, 1] >= 0, 1.0, -1.0),
                     jnp.zeros_like(radial)], 1)
    o_r, o_a = jnp.maximum(d_r, 0.0), jnp.maximum(d_a, 0.0)
    out = _safe_sqrt(o_r * o_r + o_a * o_a)
    n_out = (o_r[:, None] * n_r + o_a[:, None] * n_a) / jnp.maximum(out, 1e-12)[:, None]
    n_in = jnp.where((d_r >= d_a)[:, None], n_r, n_a)
    normal = jnp.where((out > 0)[:, None], n_out, n_in)
    return out + jnp.minimum(jnp.maximum(d_r, d_a), 0.0), normal


def _body_sdf(x, body: Body, cfg: Config):
    """Signed distance [m] from the body surface and outward unit normal, per particle."""
    rel = x - body.centre
    shape = cfg.body
    if isinstance(shape, RigidWheel):
        if cfg.dim == 3:
            return _wheel_sdf_3d(rel, shape.radius, shape.half_width)
        r2 = jnp.sum(rel * rel, axis=-1)
        d = _safe_sqrt(r2)
        normal = rel / jnp.maximum(d, 1e-12)[:, None]
        return d - shape.radius, normal
    half = jnp.asarray((shape.half_width, shape.half_height), dtype=x.dtype)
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


def _wheel_drive(body: Body, wheel: RigidWheel, t):
    """Prescribed horizontal velocity [m/s] and ω [rad/s] of the wheel at time t: ω ramped
    linearly to its target over `t_ramp` after `t_start`, v = r ω (1 − s) (eq. 2)."""
    ramp = jnp.clip((t - body.t_start) / jnp.maximum(body.t_ramp, 1e-12), 0.0, 1.0)
    omega = ramp * body.omega_target
    return wheel.radius * omega * (1.0 - body.slip), omega


def _contact(x, v, mass, body: Body, soil: SPHSoil, cfg: Config, active, acc_other=None):
    """Penalty contact forces on the particles [N/m] (`active` ones: soil) and the resultant
    on the body. The particle surface sits dx/2 from its centre.

    Friction: Coulomb, capped at the force that stops the tangential slip within the step.
    With `cfg.stick_predictor` the slip is the one the step would leave with every other
    force applied (`acc_other` [m/s²]: stresses, gravity; plus the normal contact force), so a
    sticking particle sticks exactly (the default since solver version 2026-12-14a); without
    it, the slip at the start of the step, which lets a "sticking" particle creep at about
    |a_other|·dt and made the wheel's sinkage depend on the time step (4 % lower at CFL 0.2
    than at 0.1: benchmarks/studies/bench_stick.py).

    Normal force: a penalty k·pen with damping, k = `cfg.contact_stiffness` · E · dx^(dim−2):
    in 2D a force per unit width [N/m per m of penetration], in 3D a particle's force [N/m];
    the same penetration under the same contact pressure in both, and the particle's contact
    oscillation resolved in time (√(k/m)·dt ≈ 0.15 on the clay presets at the default CFL
    0.2, in both dims and at any dx; solver versions before 2026-12-18b used k = E in 3D:
    √(k/m)·dt ≈ 1, a particle expelled within one step, and a tangent (jvp) that parted from
    finite differences at the first rim contacts)."""
    d, normal = _body_sdf(x, body, cfg)
    pen = jnp.maximum(0.5 * cfg.spacing - d, 0.0)
    touching = (pen > 0) & active
    k = cfg.contact_stiffness * soil.E * cfg.spacing ** (cfg.dim - 2)
    rel = x - body.centre
    if cfg.dim == 2:
        v_point = body.velocity + body.omega * jnp.stack([rel[:, 1], -rel[:, 0]], axis=1)
    else:  # ω about the wheel's axis y, positive rolling forward (+x)
        v_point = body.velocity + body.omega * jnp.stack(
            [rel[:, 2], jnp.zeros_like(rel[:, 0]), -rel[:, 0]], axis=1)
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
    zi = cfg.dim - 1  # vertical axis
    moment = -jnp.sum(lever[:, 0] * f[:, zi] - lever[:, zi] * f[:, 0])
    if cfg.symmetry:  # the mirror half of the soil pushes the same, the lateral forces cancel
        force_on_body = 2.0 * force_on_body * jnp.array([1.0, 0.0, 1.0], f.dtype)
        moment = 2.0 * moment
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
    """One symplectic-Euler step of the soil, the walls' stress and the rigid body (3D:
    `_step_3d`, soil and walls)."""
    if cfg.dim == 3:
        return _step_3d(state, soil, cfg)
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
    if not isinstance(cfg.body, NoBody):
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
    if isinstance(cfg.body, RigidWheel):
        new_body = _wheel_update(body, cfg, t, force, moment)
    elif isinstance(cfg.body, StripPlate):
        vz_b = jnp.where(t >= body.t_start, -body.rate, 0.0)
        vel = jnp.stack([jnp.zeros_like(vz_b), vz_b])
        new_body = dataclasses.replace(body, velocity=vel, centre=body.centre + dt * vel,
                                       force=force, moment=moment,
                                       impulse=body.impulse + dt * force,
                                       angular_impulse=body.angular_impulse + dt * moment)
    else:
        new_body = body

    return _flagged(state, cfg, new_x, new_v, new_sigma, new_rho, new_body, p_cap)


# ---------------------------------------------------------------------------------------------
# 3D: soil and walls (stress layout (σxx, σyy, σzz, σxy, σxz, σyz), z vertical)

#: the stress component k of the tensor entry (a, b) in the 3D layout
_VOIGT = ((0, 3, 4), (3, 1, 5), (4, 5, 2))
#: signs of the mirror image across the symmetry plane y = 0: vectors (x, y, z) and the
#: stress components (xx, yy, zz, xy, xz, yz) (those with one y index change sign)
_MIRROR_X = (1.0, -1.0, 1.0)
_MIRROR_S = (1.0, 1.0, 1.0, -1.0, 1.0, -1.0)


def _table(f, cfg: Config, sign=1.0, fill=0.0, lateral=False):
    """The per-particle field `f` (N,) as a neighbour table, rows indexed by the neighbour
    list: the particles, their mirror images across each plane y = p of `cfg.mirrors`
    (`sign` · f, and + 2p for the `lateral` coordinate y itself) after them, and one `fill`
    row for "no neighbour" (index `cfg.n_table`)."""
    parts = [f] + [sign * f + (2.0 * p if lateral else 0.0) for p in cfg.mirrors]
    return jnp.concatenate(parts + [jnp.full((1,), fill, f.dtype)])


def _source(nbr, cfg: Config):
    """The particle a neighbour index stands for (a mirror image's original; `cfg.n` for
    "none", which is never a soil particle)."""
    if not cfg.mirrors:
        return nbr
    return jnp.where(nbr >= cfg.n_table, cfg.n, nbr % cfg.n)


def cone_of(soil: SPHSoil, flow_stress_ratio=None):
    """The 3D Abaqus cone (β, Kt, σ0), Kt = `flow_stress_ratio` (default the soil's,
    `SPHSoil.flow_stress_ratio`), whose strength in non-dilatant plane-strain flow is the
    soil's Mohr–Coulomb c, φ (`SPHSoil.c`, `.phi` are that strength; the inverse of
    `diffterra.soil.abaqus_plane_strain_mohr_coulomb`): with J3 = 0 the cone reads
    √J2 = A p + B, A = 2 tan β / (√3 (1 + 1/Kt)), B = 2 d / (√3 (1 + 1/Kt)), and
    A = sin φ, B = c cos φ. So the 2D and 3D solvers simulate the same soil, and for the
    paper's presets the cone is Table 2's (eqs. 21–23) when Kt is the paper's."""
    from ..soil import AbaqusDruckerPrager

    k = soil.flow_stress_ratio if flow_stress_ratio is None else flow_stress_ratio
    factor = 0.5 * math.sqrt(3.0) * (1.0 + 1.0 / k)
    tan_b = factor * jnp.sin(soil.phi)
    d = factor * soil.c * jnp.cos(soil.phi)
    return AbaqusDruckerPrager(beta=jnp.arctan(tan_b), flow_stress_ratio=k,
                               yield_stress=d / (1.0 - tan_b / 3.0))


def _map_rows(fn, n_rows: int, block: int, offset: int = 0):
    """`fn(rows)` over the rows offset … offset + n_rows − 1: all at once (`rows` a slice) when
    `block` is 0 or covers them, else in blocks of `block` rows (`lax.map` over index arrays;
    the last block padded with copies of the last row), the results (pytrees of arrays with
    the rows first) put back together. Blocks keep each pass's (rows, K) intermediates in
    cache."""
    if not block or n_rows <= block:
        return fn(slice(offset, offset + n_rows))
    n_blocks = -(-n_rows // block)
    rows = jnp.minimum(jnp.arange(n_blocks * block), n_rows - 1) + offset
    out = jax.lax.map(fn, rows.reshape(n_blocks, block))
    return jax.tree.map(lambda a: a.reshape((n_blocks * block,) + a.shape[2:])[:n_rows], out)


def _tables_3d(state: State, soil: SPHSoil, cfg: Config):
    """The neighbour tables (`_table`) of the positions, densities and stresses, and the
    velocity and density with the walls' at rest and reference values."""
    ns, n = cfg.n_soil, cfg.n
    x, v, sigma, rho = state.x, state.v, state.sigma, state.rho
    is_wall = jnp.arange(n) >= ns
    v = jnp.where(is_wall[:, None], 0.0, v)
    rho = jnp.where(is_wall, soil.density, rho)
    tab_x = [_table(x[:, a], cfg, _MIRROR_X[a], 1e9, lateral=a == 1) for a in range(3)]
    tab_rho = _table(rho, cfg, 1.0, 1.0)
    tab_s = [_table(sigma[:, k], cfg, _MIRROR_S[k]) for k in range(6)]
    return tab_x, tab_rho, tab_s, v, rho


def _wall_stress_3d(rows, x, nbr, tab_x, tab_rho, tab_s, cfg: Config):
    """The wall rows' stress (rows, 6), extrapolated from their soil neighbours with the
    hydrostatic correction (Adami et al. 2012)."""
    nbr_w = nbr[rows, :cfg.wall_capacity] if cfg.wall_capacity else nbr[rows]
    dw = [x[rows, a][:, None] - tab_x[a][nbr_w] for a in range(3)]
    ww, _ = _kernel(dw[0] * dw[0] + dw[1] * dw[1] + dw[2] * dw[2], cfg.h, 3)
    wb = jnp.where(_source(nbr_w, cfg) < cfg.n_soil, ww, 0.0)
    wsum = jnp.sum(wb, axis=1)
    hyd = tab_rho[nbr_w] * cfg.gravity * dw[2]
    wall_sigma = []
    for k in range(6):
        sk = tab_s[k][nbr_w] + (hyd if k < 3 else 0.0)
        ext = jnp.sum(wb * sk, axis=1) / jnp.maximum(wsum, 1e-30)
        wall_sigma.append(jnp.where(wsum > 0, ext, 0.0))
    return jnp.stack(wall_sigma, axis=1)


def _pair_terms_3d(rows, x, nbr, tab_x, tab_rho, cfg: Config):
    """The soil rows' pair terms: their neighbour indices, x_ij (3 arrays), r², which slots
    hold a neighbour, ∇_i W_ij (3 arrays, renormalised) and ρ_j."""
    nb = nbr[rows]
    d = [x[rows, a][:, None] - tab_x[a][nb] for a in range(3)]      # x_ij components
    r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    _, fgrad = _kernel(r2, cfg.h, 3)
    valid = nb < cfg.n_table
    fgrad = jnp.where(valid, fgrad, 0.0) * cfg.grad_scale
    return nb, d, r2, valid, [fgrad * da for da in d], tab_rho[nb]


def _momentum_3d(rows, pair, v, sigma, rho, tab_s, tab_v, soil: SPHSoil, cfg: Config):
    """The soil rows' accelerations (rows, 3) [m/s²]: stress divergence, Monaghan Π and
    gravity."""
    nb, dxa, r2, valid, g, rj = pair
    h = cfg.h
    rho0 = soil.density
    mass = rho0 * cfg.spacing**3
    vi = v[rows]
    vij = [vi[:, a][:, None] - tab_v[a][nb] for a in range(3)]
    c_sound = jnp.sqrt(soil.E / rho0)
    vdotx = vij[0] * dxa[0] + vij[1] * dxa[1] + vij[2] * dxa[2]
    mu = h * vdotx / (r2 + 0.01 * h * h)
    rho_i = rho[rows]
    rho_bar = 0.5 * (rho_i[:, None] + rj)
    pi = jnp.where(vdotx < 0,
                   (-cfg.visc_alpha * c_sound * mu + cfg.visc_beta * mu * mu) / rho_bar, 0.0)
    inv_i = 1.0 / (rho_i * rho_i)
    inv_j = 1.0 / (rj * rj)
    sig = sigma[rows]
    a_k = [(sig[:, k] * inv_i)[:, None] + tab_s[k][nb] * inv_j
           - (pi if k < 3 else 0.0) for k in range(6)]
    acc = [mass * jnp.sum(sum(a_k[_VOIGT[a][b]] * g[b] for b in range(3)), axis=1)
           for a in range(3)]
    acc[2] = acc[2] - cfg.gravity
    return jnp.stack(acc, axis=1)


def _stress_forces_3d(state: State, soil: SPHSoil, cfg: Config):
    """3D counterpart of `_stress_forces`: the soil particles' accelerations (n_soil, 3)
    [m/s²], the walls' extrapolated stress (n_wall, 6) and the soil rows' pair terms
    (`_pair_terms_3d`: structure of arrays, one (n_soil, K) array per component). Wall rows
    only gather what the extrapolation needs (the soil's positions, densities and
    stresses)."""
    ns, n = cfg.n_soil, cfg.n
    tab_x, tab_rho, tab_s, v, rho = _tables_3d(state, soil, cfg)
    wall_sigma = _wall_stress_3d(slice(ns, n), state.x, state.nbr, tab_x, tab_rho, tab_s, cfg)
    rows = slice(0, ns)
    pair = _pair_terms_3d(rows, state.x, state.nbr, tab_x, tab_rho, cfg)
    tab_v = [_table(v[:, a], cfg, _MIRROR_X[a]) for a in range(3)]
    acc = _momentum_3d(rows, pair, v, state.sigma, rho, tab_s, tab_v, soil, cfg)
    return acc, wall_sigma, pair


def _rates_3d(rows, pair, new_v, tab_new_v, sigma, soil: SPHSoil, cfg: Config):
    """The soil rows' stress after the step's elastic predictor (Jaumann rate) and the
    return onto the cone (rows, 6) [Pa], and their density rate (rows,) [kg/m³/s], from the
    kicked velocities `new_v` (n_soil, 3) and their table `tab_new_v`."""
    nb, _, _, valid, g, rj = pair
    mass = soil.density * cfg.spacing**3
    vi = new_v[rows]
    dv = [jnp.where(valid, tab_new_v[a][nb] - vi[:, a][:, None], 0.0)
          for a in range(3)]                                        # v_j − v_i
    drho = -mass * jnp.sum(dv[0] * g[0] + dv[1] * g[1] + dv[2] * g[2], axis=1)
    vg = [(mass / rj) * gb for gb in g]
    grad_v = [[jnp.sum(dv[a] * vg[b], axis=1) for b in range(3)] for a in range(3)]  # L_ab
    young, nu = soil.E, soil.poisson
    shear = young / (2.0 * (1.0 + nu))
    lam = young / (3.0 * (1.0 - 2.0 * nu)) - 2.0 * shear / 3.0
    strain = [[0.5 * (grad_v[a][b] + grad_v[b][a]) for b in range(3)] for a in range(3)]
    spin = [[0.5 * (grad_v[a][b] - grad_v[b][a]) for b in range(3)] for a in range(3)]
    tr = strain[0][0] + strain[1][1] + strain[2][2]
    sigma = sigma[rows]
    sig = [[sigma[:, _VOIGT[a][b]] for b in range(3)] for a in range(3)]
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    # Jaumann: σ̇ = 2G ε̇ + λ tr(ε̇) I + W σ − σ W
    rate = jnp.stack([
        2 * shear * strain[a][b] + (lam * tr if a == b else 0.0)
        + sum(spin[a][k] * sig[k][b] - sig[a][k] * spin[k][b] for k in range(3))
        for a, b in pairs], axis=1)
    cone = cone_of(soil)
    new_sigma = return_map_3d(sigma + cfg.dt * rate, cone.beta, cone.flow_stress_ratio,
                              cone.yield_stress)
    return new_sigma, drho


def _step_3d(state: State, soil: SPHSoil, cfg: Config) -> State:
    """One symplectic-Euler step in 3D (soil, walls and the wheel): Jaumann stress rate,
    isotropic elasticity and the return onto the Abaqus cone `cone_of(soil)` (the soil's Kt,
    `SPHSoil.flow_stress_ratio`; `return_map_3d`). The dynamics run over the soil rows only;
    the walls take their extrapolated stress. With `cfg.row_block` the two passes over the
    neighbour lists (forces; stress and density rates) go over blocks of rows, the second
    recomputing the pair terms (`_map_rows`)."""
    ns, n = cfg.n_soil, cfg.n
    dt = cfg.dt
    mass = soil.density * cfg.spacing**3
    block = cfg.row_block
    if block:
        tab_x, tab_rho, tab_s, v_w, rho = _tables_3d(state, soil, cfg)
        tab_v = [_table(v_w[:, a], cfg, _MIRROR_X[a]) for a in range(3)]

        def pairs(rows):
            return _pair_terms_3d(rows, state.x, state.nbr, tab_x, tab_rho, cfg)

        acc = _map_rows(lambda rows: _momentum_3d(rows, pairs(rows), v_w, state.sigma, rho,
                                                  tab_s, tab_v, soil, cfg), ns, block)
        wall_sigma = _map_rows(lambda rows: _wall_stress_3d(rows, state.x, state.nbr, tab_x,
                                                            tab_rho, tab_s, cfg),
                               cfg.n_wall, block, offset=ns)
        pair = None
    else:
        acc, wall_sigma, pair = _stress_forces_3d(state, soil, cfg)
    v = state.v[:ns]
    x = state.x[:ns]
    body = state.body
    if isinstance(cfg.body, RigidWheel):
        f_contact, force, moment = _contact(x, v, mass, body, soil, cfg,
                                            jnp.ones(ns, bool), acc)
        acc = acc + f_contact / mass
        body = _wheel_update(body, cfg, state.t + dt, force, moment)
    new_v = v + dt * acc
    v_all = jnp.concatenate([new_v, jnp.zeros((cfg.n_wall, 3), new_v.dtype)])
    tab_new_v = [_table(v_all[:, a], cfg, _MIRROR_X[a]) for a in range(3)]
    if block:
        new_sigma, drho = _map_rows(lambda rows: _rates_3d(rows, pairs(rows), new_v, tab_new_v,
                                                           state.sigma, soil, cfg), ns, block)
    else:
        new_sigma, drho = _rates_3d(slice(0, ns), pair, new_v, tab_new_v, state.sigma, soil,
                                    cfg)
    new_x = x + dt * new_v
    for p in cfg.mirrors:  # a particle that crosses a plane comes back as its mirror image
        crossed = new_x[:, 1] < p if p == 0.0 else (new_x[:, 1] - p) * p > 0.0
        new_x = new_x.at[:, 1].set(jnp.where(crossed, 2.0 * p - new_x[:, 1], new_x[:, 1]))
        new_v = new_v.at[:, 1].set(jnp.where(crossed, -new_v[:, 1], new_v[:, 1]))
    walls = slice(ns, n)
    return _flagged(state, cfg, jnp.concatenate([new_x, state.x[walls]]),
                    jnp.concatenate([new_v, jnp.zeros_like(state.v[walls])]),
                    jnp.concatenate([new_sigma, wall_sigma]),
                    jnp.concatenate([state.rho[:ns] + dt * drho,
                                     jnp.full((cfg.n_wall,), soil.density, state.rho.dtype)]),
                    body, state.p_cap)


def _wheel_update(body: Body, cfg: Config, t, force, moment) -> Body:
    """The wheel after a step: horizontal speed and ω prescribed (`_wheel_drive`), the
    vertical motion free under the load W (2D: per unit width [N/m], 3D [N]); damped only
    while the wheel settles (t < t_start: afterwards a dashpot would carry part of W while the
    wheel sinks); no lateral motion in 3D. `force` and `moment` from the soil."""
    vx_b, omega = _wheel_drive(body, cfg.body, t)
    zi = cfg.dim - 1
    damping = jnp.where(t < body.t_start, body.damping, 0.0)
    az = (force[zi] - body.load) / body.mass - damping * body.velocity[zi]
    vz_b = body.velocity[zi] + cfg.dt * az
    vel = (jnp.stack([vx_b, vz_b]) if cfg.dim == 2
           else jnp.stack([vx_b, jnp.zeros_like(vx_b), vz_b]))
    return dataclasses.replace(body, velocity=vel, omega=omega,
                               centre=body.centre + cfg.dt * vel, force=force, moment=moment,
                               impulse=body.impulse + cfg.dt * force,
                               angular_impulse=body.angular_impulse + cfg.dt * moment)


def _flagged(state, cfg, new_x, new_v, new_sigma, new_rho, new_body, p_cap):
    """The stepped state with the failure flags of the step (see FLAGS)."""
    flags = state.flags
    finite = jnp.all(jnp.isfinite(new_x)) & jnp.all(jnp.isfinite(new_sigma)) & jnp.all(
        jnp.isfinite(new_v))
    flags = flags | jnp.where(finite, 0, 2)
    out = functools.reduce(jnp.logical_or, [
        (new_x[:, a] < cfg.domain[2 * a]) | (new_x[:, a] > cfg.domain[2 * a + 1])
        for a in range(cfg.dim)])
    flags = flags | jnp.where(jnp.any(out), 4, 0)
    vmax = jnp.max(jnp.sum(new_v * new_v, axis=1))
    flags = flags | jnp.where(vmax > cfg.v_max**2, 8, 0)
    flags = flags | jnp.where(_stale(new_x, state.x_ref, cfg), 16, 0)
    return dataclasses.replace(state, x=new_x, v=new_v, sigma=new_sigma, rho=new_rho,
                               t=state.t + cfg.dt, steps=state.steps + 1, flags=flags,
                               body=new_body, p_cap=p_cap)


def _stale(x, x_ref, cfg: Config, reach=0.0):
    """Whether a particle of `x` has moved more than half the skin less `reach` [m] from
    `x_ref` (the last rebuild's positions): past half the skin a pair within 2h may be missing
    from the list."""
    moved = jnp.sqrt(jnp.max(jnp.sum((jax.lax.stop_gradient(x) - x_ref) ** 2, axis=1)))
    return moved + reach > 0.5 * cfg.skin * cfg.spacing


def _rebuild_if_stale(state: State, cfg: Config) -> State:
    """`_rebuild` when the list could go stale within the next `cfg.rebuild_every` steps:
    the largest displacement since the last rebuild plus twice the fastest particle's speed
    over those steps reaches half the skin (`_stale`). Flag 16 still guards every step.
    Only the list is inside the condition: a condition over the whole state took about twice
    the time of a step in an ad hoc timing (not in a report; XLA copies its operands)."""
    v = jax.lax.stop_gradient(state.v)
    reach = 2.0 * cfg.rebuild_every * cfg.dt * jnp.sqrt(jnp.max(jnp.sum(v * v, axis=1)))

    def rebuild(s):
        r = _rebuild(s, cfg)
        return r.nbr, r.x_ref, r.flags

    nbr, x_ref, flags = jax.lax.cond(_stale(state.x, state.x_ref, cfg, reach), rebuild,
                                     lambda s: (s.nbr, s.x_ref, s.flags), state)
    return dataclasses.replace(state, nbr=nbr, x_ref=x_ref, flags=flags)


def _rebuild(state: State, cfg: Config) -> State:
    nbr, overflow = build_neighbours(state.x, cfg)
    return dataclasses.replace(state, nbr=nbr, x_ref=jax.lax.stop_gradient(state.x),
                               flags=state.flags | jnp.where(overflow, 1, 0))


@functools.partial(jax.jit, static_argnames=("cfg", "n_steps", "checkpoint"))
def advance(state: State, soil: SPHSoil, cfg: Config, n_steps: int, checkpoint: bool = True):
    """`n_steps` steps (a multiple of `cfg.rebuild_every`), neighbour list rebuilt every
    `cfg.rebuild_every` steps, or with `cfg.adaptive_rebuild` checked every `rebuild_every`
    steps and rebuilt only when it could go stale before the next check
    (`_rebuild_if_stale`). Each step is wrapped in `jax.checkpoint` (reverse mode stores only
    the chunk boundaries' states)."""
    if n_steps % cfg.rebuild_every:
        raise ValueError(f"n_steps={n_steps} must be a multiple of rebuild_every="
                         f"{cfg.rebuild_every}")
    one = functools.partial(step, soil=soil, cfg=cfg)
    if checkpoint:
        one = jax.checkpoint(one)

    def chunk(s, _):
        s = _rebuild_if_stale(s, cfg) if cfg.adaptive_rebuild else _rebuild(s, cfg)
        s = jax.lax.fori_loop(0, cfg.rebuild_every, lambda i, s: one(s), s)
        return s, None

    state, _ = jax.lax.scan(chunk, state, None, length=n_steps // cfg.rebuild_every)
    return state
