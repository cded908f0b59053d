"""Analytical solutions of the paper's benchmarks (Eqs. 26-30), tension positive.

Bar (§3.1), diffusivity ``alpha = k / (rho c)``, length ``L``, initial temperature 0:

* case 1: ``T(0) = 0``, ``T(L) = T2``;  case 2: ``T(0) = T(L) = T1``.

The seed text prints Eqs. 26a/b with their series exchanged (26a as printed is not zero
at t = 0). The solutions implemented here are the textbook ones they stand for, both
checked against T(x, 0) = 0 and the boundary values in the tests::

    case 1: T = T2 x/L + (2 T2/pi) sum_{n>=1} (-1)^n/n exp(-(n pi/L)^2 alpha t) sin(n pi x/L)
    case 2: T = T1 - (4 T1/pi) sum_{n odd} 1/n exp(-(n pi/L)^2 alpha t) sin(n pi x/L)

Eq. 27 (bar with u_x = 0 at both ends, 1D response, axial modulus ``Kx``):
``u = beta ∫_0^x T - (beta x/L) ∫_0^L T`` and, tension positive, the thermal axial stress
``sigma_x - sigma_x(0) = -Kx beta mean(T)`` (the paper plots its magnitude,
compression positive).

Hollow disk (§3.2): Eq. 28 for T(r); Eq. 29 for the stresses: its bracketed part is the
Timoshenko thin-disk (plane stress) solution, tension positive, depending on E beta only;
the pressure ``sigma0`` on both surfaces adds ``-sigma0`` to sigma_r and sigma_theta
(tension positive; the paper's "+ sigma0" is compression positive).

Hollow sphere (3D counterpart, not in the paper): steady radial conduction gives
``T(r) = T0 r0 (r1 - r) / (r (r1 - r0))`` (T0 at r0, 0 at r1); its thermal stresses with
free surfaces (Timoshenko & Goodier, Theory of Elasticity, §152), ``I(r) = ∫_r0^r T ρ² dρ``::

    sigma_r = 2 beta E/(1-nu) [ (r³ - r0³)/((r1³ - r0³) r³) I(r1) - I(r)/r³ ]
    sigma_t = 2 beta E/(1-nu) [ (2r³ + r0³)/(2 (r1³ - r0³) r³) I(r1) + I(r)/(2 r³) - T/2 ]

and a pressure ``sigma0`` on both surfaces adds ``-sigma0`` to both, as for the disk.
"""

from __future__ import annotations

import numpy as np


def _n_terms(t: float, L: float, alpha: float, n_min: int = 400) -> int:
    """Series terms so that the first omitted exponential is below exp(-60)."""
    if t <= 0:
        return 200_000
    return max(n_min, int(np.ceil(L / np.pi * np.sqrt(60.0 / (alpha * t)))) + 2)


def _series(x, t, L, alpha, odd_only):
    x = np.asarray(x, dtype=float)
    N = _n_terms(t, L, alpha)
    n = np.arange(1, N + 1, 2 if odd_only else 1, dtype=float)
    decay = np.exp(-(n * np.pi / L) ** 2 * alpha * t)
    arg = np.multiply.outer(x, n * np.pi / L)
    return n, decay, arg


def bar_temperature(x, t: float, case: int, T_b: float = 100.0, L: float = 1.0,
                    alpha: float = 1.0) -> np.ndarray:
    """Eq. 26: T(x, t) of the bar for ``case`` 1 (T(0)=0, T(L)=T_b) or 2 (both ends T_b)."""
    if case == 1:
        n, d, arg = _series(x, t, L, alpha, odd_only=False)
        series = np.sum((-1) ** n / n * d * np.sin(arg), axis=-1)
        return T_b * np.asarray(x) / L + 2 * T_b / np.pi * series
    if case == 2:
        n, d, arg = _series(x, t, L, alpha, odd_only=True)
        return T_b - 4 * T_b / np.pi * np.sum(d / n * np.sin(arg), axis=-1)
    raise ValueError("case must be 1 or 2")


def bar_temperature_integral(x, t: float, case: int, T_b: float = 100.0, L: float = 1.0,
                             alpha: float = 1.0) -> np.ndarray:
    """∫_0^x T(s, t) ds of Eq. 26 (term by term)."""
    x = np.asarray(x, dtype=float)
    if case == 1:
        n, d, arg = _series(x, t, L, alpha, odd_only=False)
        return T_b * x ** 2 / (2 * L) + 2 * T_b / np.pi * np.sum(
            (-1) ** n / n * d * L / (n * np.pi) * (1 - np.cos(arg)), axis=-1)
    if case == 2:
        n, d, arg = _series(x, t, L, alpha, odd_only=True)
        series = np.sum(d / n * L / (n * np.pi) * (1 - np.cos(arg)), axis=-1)
        return T_b * x - 4 * T_b / np.pi * series
    raise ValueError("case must be 1 or 2")


def bar_mean_temperature(t: float, case: int, T_b: float = 100.0, L: float = 1.0,
                         alpha: float = 1.0) -> float:
    """(1/L) ∫_0^L T dx."""
    return float(bar_temperature_integral(L, t, case, T_b, L, alpha)) / L


def bar_displacement(x, t: float, case: int, beta: float, T_b: float = 100.0,
                     L: float = 1.0, alpha: float = 1.0) -> np.ndarray:
    """Eq. 27b: u(x, t) = beta ∫_0^x T - beta x/L ∫_0^L T."""
    x = np.asarray(x, dtype=float)
    return beta * (bar_temperature_integral(x, t, case, T_b, L, alpha)
                   - x * bar_mean_temperature(t, case, T_b, L, alpha))


def bar_thermal_stress(t: float, case: int, beta: float, Kx: float, T_b: float = 100.0,
                       L: float = 1.0, alpha: float = 1.0) -> float:
    """Eq. 27a, tension positive: sigma_x - sigma_x(t=0) = -Kx beta mean(T)."""
    return -Kx * beta * bar_mean_temperature(t, case, T_b, L, alpha)


def hollow_disk_temperature(r, T0: float, r0: float = 0.5, r1: float = 5.0) -> np.ndarray:
    """Eq. 28: T(r) = T0 ln(r1/r) / ln(r1/r0)."""
    return T0 * np.log(r1 / np.asarray(r, dtype=float)) / np.log(r1 / r0)


def hollow_disk_stress(r, T0: float, E: float, beta: float, r0: float = 0.5,
                       r1: float = 5.0, sigma0: float = 0.0):
    """Eq. 29a-b, tension positive: (sigma_r, sigma_theta) with a pressure ``sigma0``
    on both surfaces (sigma_r_theta = 0, Eq. 29c). ``E`` is the 2D (plane stress)
    Young's modulus, ``E = 2K(1 - nu)``."""
    r = np.asarray(r, dtype=float)
    c = E * beta * T0 / (2 * r ** 2 * np.log(r1 / r0))
    lg = np.log(r0 / r1) * r0 ** 2 / (r1 ** 2 - r0 ** 2)
    s_r = c * ((r ** 2 - r1 ** 2) * lg + r ** 2 * np.log(r / r1))
    s_t = c * ((r ** 2 + r1 ** 2) * lg + r ** 2 * np.log(r / r1) + r ** 2)
    return s_r - sigma0, s_t - sigma0


def hollow_disk_displacement(r, T0: float, E: float, nu: float, beta: float,
                             r0: float = 0.5, r1: float = 5.0, sigma0: float = 0.0):
    """Radial displacement u_r(r) of the plane-stress disk (2D law) from Eq. 29 and the
    initial stress: u_r = r eps_theta, eps_theta = (s_t - nu s_r)/E + beta T with
    (s_r, s_t) the stress changes from the initial state -sigma0 I."""
    s_r, s_t = hollow_disk_stress(r, T0, E, beta, r0, r1, 0.0)
    T = hollow_disk_temperature(r, T0, r0, r1)
    return np.asarray(r) * ((s_t - nu * s_r) / E + beta * T)


def polar_stress(x, sigma):
    """Eq. 30: Cartesian stresses ``sigma`` (n, 2, 2) at points ``x`` (n, 2) to
    (sigma_r, sigma_theta, sigma_r_theta), each (n,)."""
    x = np.asarray(x)
    th = np.arctan2(x[:, 1], x[:, 0])
    c, s = np.cos(th), np.sin(th)
    sxx, syy, sxy = sigma[:, 0, 0], sigma[:, 1, 1], 0.5 * (sigma[:, 0, 1] + sigma[:, 1, 0])
    s_r = c ** 2 * sxx + 2 * s * c * sxy + s ** 2 * syy
    s_t = s ** 2 * sxx - 2 * s * c * sxy + c ** 2 * syy
    s_rt = s * c * (syy - sxx) + (c ** 2 - s ** 2) * sxy
    return s_r, s_t, s_rt


def ring_average(x, values, r_edges):
    """Average point ``values`` (n, ...) at points ``x`` (n, 2) over rings
    ``r_edges[i] <= r < r_edges[i+1]`` (the paper's averaging over theta, Fig. 10).
    Returns (r_mean, mean_values) per non-empty ring."""
    x, values = np.asarray(x), np.asarray(values)
    r = np.hypot(x[:, 0], x[:, 1])
    idx = np.digitize(r, r_edges) - 1
    keep = [i for i in range(len(r_edges) - 1) if np.any(idx == i)]
    r_mean = np.array([r[idx == i].mean() for i in keep])
    v_mean = np.array([values[idx == i].mean(axis=0) for i in keep])
    return r_mean, v_mean


def hollow_sphere_temperature(r, T0: float, r0: float = 0.5, r1: float = 5.0) -> np.ndarray:
    """Steady radial temperature of the hollow sphere, T(r0) = T0, T(r1) = 0."""
    r = np.asarray(r, dtype=float)
    return T0 * r0 * (r1 - r) / (r * (r1 - r0))


def _sphere_moment(r, T0, r0, r1):
    """I(r) = ∫_r0^r T(ρ) ρ² dρ of :func:`hollow_sphere_temperature`."""
    A = T0 * r0 / (r1 - r0)
    return A * (0.5 * r1 * (r ** 2 - r0 ** 2) - (r ** 3 - r0 ** 3) / 3.0)


def hollow_sphere_stress(r, T0: float, E: float, nu: float, beta: float, r0: float = 0.5,
                         r1: float = 5.0, sigma0: float = 0.0):
    """Thermal stresses (sigma_r, sigma_t) of the hollow sphere (module doc), tension
    positive, with the pressure ``sigma0`` on both surfaces."""
    r = np.asarray(r, dtype=float)
    c = 2.0 * beta * E / (1.0 - nu)
    Ib, Ir = _sphere_moment(r1, T0, r0, r1), _sphere_moment(r, T0, r0, r1)
    T = hollow_sphere_temperature(r, T0, r0, r1)
    d3 = r1 ** 3 - r0 ** 3
    sr = c * ((r ** 3 - r0 ** 3) / (d3 * r ** 3) * Ib - Ir / r ** 3)
    st = c * ((2 * r ** 3 + r0 ** 3) / (2 * d3 * r ** 3) * Ib + Ir / (2 * r ** 3) - 0.5 * T)
    return sr - sigma0, st - sigma0


def spherical_stress(x, sigma):
    """Radial and mean hoop stress (sigma_rr, (tr sigma - sigma_rr)/2) of 3D stresses
    ``sigma`` (n, 3, 3) at points ``x`` (n, 3)."""
    x = np.asarray(x, dtype=float)
    n = x / np.linalg.norm(x, axis=1, keepdims=True)
    srr = np.einsum("ni,nij,nj->n", n, sigma, n)
    return srr, 0.5 * (np.trace(sigma, axis1=1, axis2=2) - srr)
