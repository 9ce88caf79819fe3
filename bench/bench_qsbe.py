#!/usr/bin/env python3
"""Benchmark the full QSBE model: a 100 x 100 (St, theta_m) grid, time and accuracy.

Accuracy is checked on a subset of grid points against scipy adaptive quadrature (dblquad) of
the analytic alpha-derivative integrand cos(theta)(1 + 2 k atan k), and on a few points against a
central difference in alpha of the moment itself. Prints its figures; exits 1 if either target
(< 1 s, < 1e-6) is missed.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import dblquad

from flap_analysis import qsbe

LHAT = qsbe.DEFAULT_SPAN_RATIO


def adaptive_factor(st: float, theta_m: float) -> float:
    st_sa = st * theta_m / math.sin(theta_m)

    def integrand(rhat, phi):
        k = math.pi * st_sa * rhat * math.sin(phi)
        return math.cos(theta_m * math.cos(phi)) * (1 + 2 * k * math.atan(k))
    val, _ = dblquad(integrand, 0, 2 * math.pi, 1 - LHAT, 1, epsabs=1e-12, epsrel=1e-12)
    return val / (2 * math.pi * LHAT)


def adaptive_moment_slope(st: float, theta_m: float, h: float = 1e-4) -> float:
    st_sa = st * theta_m / math.sin(theta_m)

    def moment(alpha):
        def integrand(rhat, phi):
            k = math.pi * st_sa * rhat * math.sin(phi)
            ux, un = 1 + k * math.sin(alpha), k * math.cos(alpha)
            speed2 = ux * ux + un * un
            return math.cos(theta_m * math.cos(phi)) * math.asin((math.sin(alpha) + k) / math.sqrt(speed2)) * speed2
        return dblquad(integrand, 0, 2 * math.pi, 1 - LHAT, 1, epsabs=1e-13, epsrel=1e-12)[0] / (2 * math.pi * LHAT)
    return (moment(h) - moment(-h)) / (2 * h)


def main() -> int:
    st = np.linspace(0.0, 0.6, 100)
    theta = np.radians(np.linspace(1.0, 80.0, 100))
    qsbe.slope_factor_full(0.1)          # warm the quadrature caches
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        grid = qsbe.slope_factor_full(st[:, None], theta[None, :], LHAT, gliding_at_zero=False)
        times.append(time.perf_counter() - t0)
    print(f'full QSBE, {grid.shape[0]}x{grid.shape[1]} (St 0-0.6, theta_m 1-80 deg): '
          f'best {min(times) * 1e3:.1f} ms, median {np.median(times) * 1e3:.1f} ms')
    rng = np.random.default_rng(0)
    idx = [(int(i), int(j)) for i, j in zip(rng.integers(1, 100, 40), rng.integers(0, 100, 40))]
    idx += [(99, 99), (99, 0), (1, 99)]
    t0 = time.perf_counter()
    errs = [abs(grid[i, j] - adaptive_factor(st[i], theta[j])) for i, j in idx]
    t_ref = time.perf_counter() - t0
    print(f'max |error| vs adaptive quadrature (dblquad, {len(idx)} grid points): {max(errs):.2e} '
          f'(reference took {t_ref:.1f} s, {t_ref / len(idx) * 1e3:.0f} ms/point)')
    diffs = [abs(qsbe.slope_factor_full(s, math.pi / 6) - adaptive_moment_slope(s, math.pi / 6))
             for s in (0.1, 0.3, 0.51)]
    print(f'max |error| vs central difference of the adaptive moment integral (3 points): {max(diffs):.2e}')
    ok = min(times) < 1.0 and max(errs) < 1e-6 and max(diffs) < 1e-6
    print('targets (< 1 s for the grid, < 1e-6 error):', 'met' if ok else 'MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
