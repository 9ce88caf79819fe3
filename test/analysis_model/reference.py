"""Independent reference numbers for the model tests: scipy adaptive quadrature on the paper's
dimensional formulas (SI vector geometry), no code shared with flap_analysis.qsbe."""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import dblquad, quad

R, L, U = 0.313, 0.25, 4.0   # Table 1 geometry, any U (the factor depends on St only)


def frequency_for(st_table: float, theta_m: float, r_tip: float = R, u: float = U) -> float:
    """f from Table 1's St = 2 R sin(theta_m) f / U."""
    return st_table * u / (2 * r_tip * math.sin(theta_m))


def blade_moment(t: float, r: float, alpha: float, f: float, theta_m: float, variant: str = 'full') -> float:
    """c_M_LE / a0 of one blade element at time t, radius r (eq. 3 with the SI's vectors)."""
    theta = theta_m * math.cos(2 * math.pi * f * t)
    thetadot = -2 * math.pi * f * theta_m * math.sin(2 * math.pi * f * t)
    vx, vn = -r * thetadot * math.sin(alpha), -r * thetadot * math.cos(alpha)
    ux, un = vx + U, vn
    cx, cy = -math.cos(alpha), math.sin(alpha)
    speed = math.hypot(ux, un)
    cross = -(cx * un - cy * ux)      # sign chosen so alpha_eff = alpha without flapping (SI closed form)
    a_eff = math.asin(cross / speed)
    cos_term = 1.0 if variant == 'no_cos' else math.cos(theta)
    aoa = alpha if variant == 'geometric_aoa' else a_eff
    wind = 1.0 if variant == 'no_wind' else (speed / U) ** 2
    return cos_term * aoa * wind


def cycle_span_mean(fun, f: float, span: float = L, r_tip: float = R) -> float:
    """f/l * int_0^{1/f} int_{R-l}^{R} fun(t, r) dr dt by adaptive quadrature."""
    val, _ = dblquad(lambda r, t: fun(t, r), 0.0, 1.0 / f, r_tip - span, r_tip, epsabs=1e-13, epsrel=1e-12)
    return val * f / span


def slope_factor(st_table: float, theta_m: float = math.pi / 6, variant: str = 'full', h: float = 1e-4) -> float:
    """Central difference in alpha of the cycle and span mean, over a0."""
    f = frequency_for(st_table, theta_m)
    plus = cycle_span_mean(lambda t, r: blade_moment(t, r, h, f, theta_m, variant), f)
    minus = cycle_span_mean(lambda t, r: blade_moment(t, r, -h, f, theta_m, variant), f)
    return (plus - minus) / (2 * h)


def effective_wind(st_table: float, theta_m: float, alpha: float, power: int) -> float:
    """< |u_eff/U|^power > over span and cycle."""
    f = frequency_for(st_table, theta_m)

    def speed(t, r):
        thetadot = -2 * math.pi * f * theta_m * math.sin(2 * math.pi * f * t)
        ux = U - r * thetadot * math.sin(alpha)
        un = -r * thetadot * math.cos(alpha)
        return (math.hypot(ux, un) / U) ** power
    return cycle_span_mean(speed, f)


def bessel_j0(x: float) -> float:
    return quad(lambda p: math.cos(x * math.cos(p)), 0, math.pi, epsabs=1e-14)[0] / math.pi


def bessel_j1_over_x(x: float) -> float:
    """J1(x)/x from the Poisson integral (1/pi) int_0^pi cos(x cos p) sin^2 p dp."""
    return quad(lambda p: math.cos(x * math.cos(p)) * math.sin(p) ** 2, 0, math.pi, epsabs=1e-14)[0] / math.pi


def span_mean_rhat2(lhat: float) -> float:
    return quad(lambda r: r * r, 1 - lhat, 1)[0] / lhat


def linear_slope(x, y) -> float:
    return float(np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)[0])
