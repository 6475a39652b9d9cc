"""Soil calibration: Mohr–Coulomb → Drucker–Prager (eqs. 21–23) and elastic modulus (eq. 24).

Two Drucker–Prager conventions live here:

- `abaqus_drucker_prager(c, phi)`: the paper's linear Drucker–Prager in Abaqus form
  (eqs. 17–23): friction angle β, flow-stress ratio Kt and compressive yield stress σ0 that
  reproduce Table 2 from Table 3's c and φ.
- `plane_strain_drucker_prager(c, phi, flow=...)`: the (α_φ, k_c) of f = α_φ I1 + √J2 − k_c
  that matches Mohr–Coulomb in plane strain, for associated flow (Bui et al. 2008, eq. 22) or
  for non-dilatant flow (ψ = 0, the paper's Table 2 and the SPH solver's flow rule).

`abaqus_plane_strain_mohr_coulomb(dp)` goes the other way: the Mohr–Coulomb (c, φ) that has the
strength of an Abaqus cone in non-dilatant plane-strain flow. For the paper's cone (Table 2,
from Table 3 by eqs. 21–23) that is c' = (2/√3) c cos φ / cos φ', sin φ' = (2/√3) sin φ: the
soil the paper simulated is 2/√3 ≈ 1.155 times as strong in plane-strain flow as the lab's
Mohr–Coulomb soil it was matched to (the Kt-rounded cone lies outside the Mohr–Coulomb
hexagon between its compression and extension corners).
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


def plane_strain_drucker_prager(c, phi, flow: str = "associated") -> PlaneStrainDruckerPrager:
    """Drucker–Prager constants matching Mohr–Coulomb (c [Pa], φ [rad]) in plane strain.

    The match depends on the flow rule, because plane strain (ε_yy = 0) fixes the
    out-of-plane stress at yield through the plastic flow direction:

    - ``flow="associated"`` (ψ = φ; Bui et al. 2008, eq. 22): s_yy = −2α_φ√J2 at yield and
      α_φ = tan φ / √(9 + 12 tan² φ),  k_c = 3c / √(9 + 12 tan² φ).
    - ``flow="non-dilatant"`` (ψ = 0: deviatoric flow, so s_yy = 0 at yield, Lode angle 0):
      √J2 = c cos φ + p sin φ, i.e. α_φ = sin φ / 3,  k_c = c cos φ.
    """
    if flow == "associated":
        t = jnp.tan(phi)
        root = jnp.sqrt(9.0 + 12.0 * t * t)
        return PlaneStrainDruckerPrager(alpha_phi=t / root, k_c=3.0 * c / root)
    if flow == "non-dilatant":
        return PlaneStrainDruckerPrager(alpha_phi=jnp.sin(phi) / 3.0, k_c=c * jnp.cos(phi))
    raise ValueError(f"flow must be 'associated' or 'non-dilatant', got {flow!r}")


def abaqus_plane_strain_mohr_coulomb(dp: AbaqusDruckerPrager):
    """(c [Pa], φ [rad]) of the Mohr–Coulomb soil whose strength in non-dilatant plane-strain
    flow equals that of an Abaqus linear Drucker–Prager cone (β, Kt, σ0; hardening given in
    uniaxial compression, as in the paper's Table 2).

    Abaqus: t − p tan β − d = 0 with t = ½ q [1 + 1/Kt − (1 − 1/Kt)(r/q)³] and
    d = (1 − tan β / 3) σ0. Non-dilatant plane-strain flow has s_yy = 0, so J3 = 0, r = 0 and
    t = ½ q (1 + 1/Kt); with q = √(3 J2): √J2 = A p + B, A = 2 tan β / (√3 (1 + 1/Kt)),
    B = 2 d / (√3 (1 + 1/Kt)). Mohr–Coulomb at the same Lode angle: √J2 = c cos φ + p sin φ,
    so sin φ = A and c = B / cos φ. Needs A < 1.
    """
    t = jnp.tan(dp.beta)
    kt = dp.flow_stress_ratio
    d = (1.0 - t / 3.0) * dp.yield_stress
    denom = jnp.sqrt(3.0) * (1.0 + 1.0 / kt)
    a, b = 2.0 * t / denom, 2.0 * d / denom
    phi = jnp.arcsin(a)
    return b / jnp.cos(phi), phi


def elastic_modulus(compression_modulus, poisson):
    """Eq. 24: E = Es (1 − 2ν²/(1 − ν)) [Pa] from the oedometric compression modulus Es [Pa]."""
    nu = poisson
    return compression_modulus * (1.0 - 2.0 * nu * nu / (1.0 - nu))


def compression_modulus(elastic_modulus_, poisson):
    """Inverse of eq. 24: Es = E / (1 − 2ν²/(1 − ν)) [Pa]."""
    nu = poisson
    return elastic_modulus_ / (1.0 - 2.0 * nu * nu / (1.0 - nu))
