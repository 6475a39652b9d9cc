"""Soil parameters of the SPH solver (Drucker–Prager, elastic–perfectly plastic) and presets.

The solver uses the plane-strain Drucker–Prager match to Mohr–Coulomb of Bui et al. (2008):
f = α_φ I1 + √J2 − k_c (tension positive), α_φ = tan φ / √(9 + 12 tan²φ),
k_c = 3c / √(9 + 12 tan²φ) (`diffterra.soil.plane_strain_drucker_prager`), with a
non-dilatant return (ψ = 0, the paper's Table 2 dilation angle).

How this relates to the paper's Table 2 (Abaqus linear Drucker–Prager): Table 2's friction
angle β, flow-stress ratio Kt and compressive yield stress σ0 follow from Table 3's c and φ by
eqs. 21–23 (`diffterra.soil.abaqus_drucker_prager`, within 1 %). Abaqus's Kt < 1 makes the
yield surface depend on the third invariant; the solver's cone is circular in the deviatoric
plane (Kt = 1) and is matched to Mohr–Coulomb in plane strain instead, which is exact for the
plane-strain scenes here. So the solver takes c and φ (Table 3) and E, ν (Table 2); β, σ0 and
Kt are not inputs.

Density: not in the paper. A moist, tilled sandy clay at 15–20 % water content has a bulk
density of about 1.7–1.9 t/m³; 1850 kg/m³ is taken for both clays. It sets the geostatic
stress (ρ g z ≈ 7 kPa at 0.4 m, small against the ~100 kPa under the wheel) and the wave
speed (time step), not the strength.
"""

from __future__ import annotations

import dataclasses
import math

import jax

__all__ = ["SPH_SOILS", "SPHSoil"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SPHSoil:
    """Elasto-plastic soil for the SPH solver (all fields traced: differentiable).

    E [Pa], poisson [-], density [kg/m³], c [Pa] cohesion, phi [rad] friction angle.

    Optional compaction cap (off unless `cap_pressure` > 0; the paper's soil has none):
    `cap_pressure` p_c0 [Pa], the mean pressure up to which the soil is elastic in isotropic
    compression (preconsolidation); beyond it the soil compacts plastically and hardens as
    p_c = p_c0 · exp(εv_p / λ*), `compression_index` λ* [-] (plastic volumetric strain per
    e-fold of pressure: Cam-clay's λ/(1 + e)). See `_solver.cap_return`.
    """

    E: object
    poisson: object
    density: object
    c: object
    phi: object
    cap_pressure: object = 0.0
    compression_index: object = 0.05

    def replace(self, **changes) -> SPHSoil:
        return dataclasses.replace(self, **changes)


SPH_SOILS = {
    # paper Table 2 (E, ν) and Table 3 (c, φ); density: see the module docstring
    "clay-w15": SPHSoil(E=4.3e6, poisson=0.44, density=1850.0, c=10.9e3,
                        phi=math.radians(13.0)),
    "clay-w20": SPHSoil(E=3.3e6, poisson=0.43, density=1850.0, c=4.1e3,
                        phi=math.radians(17.5)),
    # dry granular column of the collapse validation (Bui et al. 2008, Lube/Lajeunesse 2005)
    "dry-sand": SPHSoil(E=5.84e6, poisson=0.3, density=2040.0, c=0.0, phi=math.radians(22.0)),
}
