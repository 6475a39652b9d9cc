"""Independent reference Bekker–Wong model: plain Python floats, scipy.integrate.quad, brentq.

Written straight from the paper's equations (section 2) with none of diffterra's code: the
equivalent angle θe uses the division of eq. (8), cos θ − cos θf is evaluated directly, and
the integrals use adaptive QUADPACK quadrature with a breakpoint at θm. Used by the tests
(tight tolerances) and by the benchmark as the "plain SciPy" implementation.
"""

from __future__ import annotations

import math

from scipy import integrate, optimize


def angles(z, r, a0, a1, b0, b1, s):
    # eq. (5); for tiny z/r the same angle as 2 asin(sqrt(z/2r)), which avoids 1 - z/r rounding
    theta_f = math.acos(1.0 - z / r) if z > 1e-3 * r else 2.0 * math.asin(math.sqrt(z / (2 * r)))
    return theta_f, (a0 + a1 * s) * theta_f, (b0 + b1 * s) * theta_f


def stresses(theta, z, s, r, b, kc, kphi, n, c, phi, K, a0, a1, b0, b1):
    tf, tm, tr = angles(z, r, a0, a1, b0, b1, s)
    te = theta
    if theta < tm:  # eq. (8): equivalent angle on the rear part
        te = tf - (theta - tr) * (tf - tm) / (tm - tr)
    # cos θe − cos θf as a product (no cancellation at small angles)
    gap = 2.0 * math.sin(0.5 * (tf + te)) * math.sin(0.5 * (tf - te))
    sigma = r**n * (kc / b + kphi) * max(gap, 0.0) ** n
    ratio = (1.0 - s) if s >= 0 else 1.0 / (1.0 + s)
    j = r * ((tf - theta) - ratio * (math.sin(tf) - math.sin(theta)))
    tau = (c + sigma * math.tan(phi)) * math.copysign(1.0 - math.exp(-abs(j) / K), j)
    return sigma, tau


def forces(z, s, r, b, kc, kphi, n, c, phi, K, a0, a1, b0, b1, epsrel=1e-13):
    """(Fx, Fz, T) [N, N, N·m] at sinkage z [m] and slip s by adaptive quadrature."""
    p = (r, b, kc, kphi, n, c, phi, K, a0, a1, b0, b1)
    tf, tm, tr = angles(z, r, a0, a1, b0, b1, s)

    def integrate_piece(kind, lo, hi):
        if hi <= lo:
            return 0.0

        def f(theta):
            sigma, tau = stresses(theta, z, s, *p)
            if kind == "x":
                return tau * math.cos(theta) - sigma * math.sin(theta)
            if kind == "z":
                return sigma * math.cos(theta) + tau * math.sin(theta)
            return tau

        val, _ = integrate.quad(f, lo, hi, epsabs=0.0, epsrel=epsrel, limit=500)
        return val

    out = []
    for kind in "xzt":
        total = integrate_piece(kind, tm, tf) + integrate_piece(kind, tr, tm)
        out.append(total)
    fx, fz, ti = out
    return r * b * fx, r * b * fz, r * r * b * ti


def solve(W, s, r, b, kc, kphi, n, c, phi, K, a0, a1, b0, b1, epsrel=1e-13):
    """Sinkage z [m] with Fz(z) = W by brentq on (0, r], then (z, Fx, Fz, T)."""
    p = (r, b, kc, kphi, n, c, phi, K, a0, a1, b0, b1)

    def g(z):
        return forces(z, s, *p, epsrel=epsrel)[1] - W

    z = optimize.brentq(g, 1e-14 * r, r, xtol=1e-300, rtol=1e-15, maxiter=200)
    fx, fz, t = forces(z, s, *p, epsrel=epsrel)
    return z, fx, fz, t


def params(wheel, soil, angles_):
    """Flatten diffterra pytrees into the positional tuple used above (floats)."""
    return tuple(float(x) for x in (wheel.radius, wheel.width, soil.kc, soil.kphi, soil.n,
                                    soil.c, soil.phi, soil.K, angles_.a0, angles_.a1,
                                    angles_.b0, angles_.b1))
