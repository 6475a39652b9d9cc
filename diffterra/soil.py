"""Soil calibration: Mohr–Coulomb → Drucker–Prager (eqs. 21–23) and elastic modulus (eq. 24).

Two Drucker–Prager conventions live here:

- `abaqus_drucker_prager(c, phi)`: the paper's linear Drucker–Prager in Abaqus form
  (eqs. 17–23): friction angle β, flow-stress ratio Kt and compressive yield stress σ0 that
  reproduce Table 2 from Table 3's c and φ.
- `plane_strain_drucker_prager(c, phi)`: the (α_φ, k_c) of f = α_φ I1 + √J2 − k_c that matches
  Mohr–Coulomb in plane strain (Bui et al. 2008, eq. 22), the form an SPH soil solver uses.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class AbaqusDruckerPrager:
    """β [rad] (eq. 22), Kt [-] (eq. 21) and σ0 [Pa] (eq. 23)."""

    beta: object
    flow_stress_ratio: object
    yield_stress: object


@dataclasses.dataclass(frozen=True)
class PlaneStrainDruckerPrager:
    """f = α_φ I1 + √J2 − k_c (tension positive): α_φ [-], k_c [Pa]."""

    alpha_phi: object
    k_c: object


def abaqus_drucker_prager(c, phi) -> AbaqusDruckerPrager:
    """Paper eqs. 21–23 from Mohr–Coulomb cohesion c [Pa] and friction angle φ [rad].

    Kt = (3 − sin φ)/(3 + sin φ); tan β = 6 sin φ/(3 − sin φ); σ0 = 2c cos φ/(1 − sin φ).
    """
    s = jnp.sin(phi)
    return AbaqusDruckerPrager(
        beta=jnp.arctan(6.0 * s / (3.0 - s)),
        flow_stress_ratio=(3.0 - s) / (3.0 + s),
        yield_stress=2.0 * c * jnp.cos(phi) / (1.0 - s),
    )


def plane_strain_drucker_prager(c, phi) -> PlaneStrainDruckerPrager:
    """Drucker–Prager constants matching Mohr–Coulomb in plane strain (Bui et al. 2008):

    α_φ = tan φ / √(9 + 12 tan² φ),  k_c = 3c / √(9 + 12 tan² φ).
    """
    t = jnp.tan(phi)
    root = jnp.sqrt(9.0 + 12.0 * t * t)
    return PlaneStrainDruckerPrager(alpha_phi=t / root, k_c=3.0 * c / root)


def elastic_modulus(compression_modulus, poisson):
    """Eq. 24: E = Es (1 − 2ν²/(1 − ν)) [Pa] from the oedometric compression modulus Es [Pa]."""
    nu = poisson
    return compression_modulus * (1.0 - 2.0 * nu * nu / (1.0 - nu))


def compression_modulus(elastic_modulus_, poisson):
    """Inverse of eq. 24: Es = E / (1 − 2ν²/(1 − ν)) [Pa]."""
    nu = poisson
    return elastic_modulus_ / (1.0 - 2.0 * nu * nu / (1.0 - nu))
