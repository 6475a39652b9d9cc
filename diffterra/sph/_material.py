"""Soil parameters of the SPH solver (Drucker–Prager, elastic–perfectly plastic) and presets.

The solver's cone is f = α_φ I1 + √J2 − k_c (tension positive) with a non-dilatant return
(ψ = 0, the paper's Table 2 dilation angle), matched to the soil's Mohr–Coulomb c, φ for that
flow rule: α_φ = sin φ / 3, k_c = c cos φ (`diffterra.soil.plane_strain_drucker_prager(...,
flow="non-dilatant")`; non-dilatant plane-strain flow has s_yy = 0, Lode angle 0, where this
is exact). `SPHSoil.c` and `.phi` are therefore the Mohr–Coulomb strength of the simulated soil
in plane-strain flow.

How the presets relate to the paper. The paper simulated (FEM–SPH, Abaqus) the soil of
Table 2: linear Drucker–Prager with friction angle β, flow-stress ratio Kt and compressive
yield stress σ0, which follow from the lab's Table 3 c and φ by eqs. 21–23
(`diffterra.soil.abaqus_drucker_prager`, within 1 %). That cone is exact against Mohr–Coulomb
in triaxial compression and extension only; at Lode angle 0 (plane-strain flow, the flow under
the wheel and the plates) its Kt-rounded section lies outside the Mohr–Coulomb hexagon, and it
is exactly 2/√3 ≈ 1.155 times as strong (`diffterra.soil.abaqus_plane_strain_mohr_coulomb`).
The presets `clay-w15` and `clay-w20` are the paper's simulated soil: c, φ of that cone in
plane-strain flow (20 % clay: 4.81 kPa and 20.3° against the lab's 4.1 kPa and 17.5°). The
presets `clay-w15-lab` and `clay-w20-lab` take Table 3's c and φ directly (the lab's
Mohr–Coulomb soil): about 1.4 times less bearing capacity (c Nc), and in plane strain the wheel
then bulldozes (sinkage 60–180 mm, a bow wave growing with travel, negative drawbar pull).

The presets `clay-w15-cap` and `clay-w20-cap` are NOT the paper's soil: the paper's simulated
soil plus the optional compaction cap with assumed values p_c0 = 10 kPa, λ* = 0.05 (those of
the plate test with the cap; no lab test in the paper gives them). In plane strain the
perfectly plastic cone flows at constant volume, so a wheel cannot leave a rut, only push the
soil ahead (`benchmarks/results/steady.md`); the cap lets the soil compact, as Bekker's
pressure–sinkage law and the Bekker–Wong rut assume. A what-if for the calibration.

Density: not in the paper. A moist, tilled sandy clay at 15–20 % water content has a bulk
density of about 1.7–1.9 t/m³; 1850 kg/m³ is taken for both clays. It sets the geostatic
stress (ρ g z ≈ 7 kPa at 0.4 m, small against the ~100 kPa under the wheel) and the wave
speed (time step), not the strength.
"""

from __future__ import annotations

import dataclasses
import math

import jax
from jax.typing import ArrayLike

__all__ = ["SPH_SOILS", "SPHSoil"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SPHSoil:
    """Elasto-plastic soil for the SPH solver (all fields traced: differentiable).

    E [Pa], poisson [-], density [kg/m³], c [Pa] cohesion, phi [rad] friction angle.

    `flow_stress_ratio` Kt [-] (paper eq. 18): the 3D solver's cone is the Abaqus linear
    Drucker–Prager cone with this Kt whose plane-strain strength is c, φ (`_solver.cone_of`);
    1 makes it circular; Abaqus needs Kt ≥ 0.778 for a convex cone. The 2D solver does not
    use it (in plane-strain flow the cone's strength is c, φ whatever Kt).

    Optional compaction cap (off unless `cap_pressure` > 0; the paper's soil has none):
    `cap_pressure` p_c0 [Pa], the mean pressure up to which the soil is elastic in isotropic
    compression (preconsolidation); beyond it the soil compacts plastically and hardens as
    p_c = p_c0 · exp(εv_p / λ*), `compression_index` λ* [-] (plastic volumetric strain per
    e-fold of pressure: Cam-clay's λ/(1 + e)). See `_solver.cap_return`.
    """

    E: ArrayLike
    poisson: ArrayLike
    density: ArrayLike
    c: ArrayLike
    phi: ArrayLike
    cap_pressure: ArrayLike = 0.0
    compression_index: ArrayLike = 0.05
    flow_stress_ratio: ArrayLike = 1.0

    def replace(self, **changes) -> SPHSoil:
        return dataclasses.replace(self, **changes)


def _paper_kt(phi: float) -> float:
    """Kt = (3 − sin φ)/(3 + sin φ) (paper eq. 21), rounded to 1e-6 (part of a 3D run's
    cache key)."""
    s = math.sin(phi)
    return round((3.0 - s) / (3.0 + s), 6)


def _paper_simulated(lab: SPHSoil) -> SPHSoil:
    """The paper's Abaqus cone (eqs. 21–23 from the lab c, φ) as plane-strain c, φ, rounded to
    0.1 Pa and 1e-6 rad (the same values whether JAX computes them in float32 or float64:
    they are part of the run cache's key), keeping the cone's Kt for the 3D solver."""
    from ..soil import abaqus_drucker_prager, abaqus_plane_strain_mohr_coulomb

    c, phi = abaqus_plane_strain_mohr_coulomb(abaqus_drucker_prager(lab.c, lab.phi))
    return lab.replace(c=round(float(c), 1), phi=round(float(phi), 6))


_LAB = {
    # paper Table 2 (E, ν) and Table 3 (c, φ); density: see the module docstring; Kt of
    # eq. 21 (the cone that matches Mohr–Coulomb in triaxial compression and extension)
    "clay-w15-lab": SPHSoil(E=4.3e6, poisson=0.44, density=1850.0, c=10.9e3,
                            phi=math.radians(13.0), flow_stress_ratio=_paper_kt(
                                math.radians(13.0))),
    "clay-w20-lab": SPHSoil(E=3.3e6, poisson=0.43, density=1850.0, c=4.1e3,
                            phi=math.radians(17.5), flow_stress_ratio=_paper_kt(
                                math.radians(17.5))),
}

SPH_SOILS = {
    "clay-w15": _paper_simulated(_LAB["clay-w15-lab"]),
    "clay-w20": _paper_simulated(_LAB["clay-w20-lab"]),
    **_LAB,
    # the paper's simulated soil with an assumed compaction cap (see the module docstring)
    "clay-w15-cap": _paper_simulated(_LAB["clay-w15-lab"]).replace(cap_pressure=10e3,
                                                                    compression_index=0.05),
    "clay-w20-cap": _paper_simulated(_LAB["clay-w20-lab"]).replace(cap_pressure=10e3,
                                                                    compression_index=0.05),
    # dry granular column of the collapse validation (Bui et al. 2008, Lube/Lajeunesse 2005);
    # not Wong's "dry-sand" of the Bekker–Wong presets (`diffterra.presets.PRESETS`)
    "collapse-sand": SPHSoil(E=5.84e6, poisson=0.3, density=2040.0, c=0.0, phi=math.radians(22.0),
                        flow_stress_ratio=_paper_kt(math.radians(22.0))),
}
