"""Quasi-steady blade-element (QSBE) model of pitch stiffness (Gissler & Breuer, eqs. 3-12 and SI).

Strouhal convention
-------------------
Every public ``strouhal`` argument and result is Table 1's ``St = 2 R sin(theta_m) f / U``.
The model itself uses the exact kinematics ``theta = theta_m cos(2 pi f t)``, so the flapping
velocity at radius ``r`` is ``r dtheta/dt = -2 pi f theta_m r sin(2 pi f t)``; divided by U that
is ``-pi St_sa rhat sin(phi)`` with the small-angle Strouhal ``St_sa = 2 R theta_m f / U =
St theta_m / sin(theta_m)`` (:func:`small_angle_strouhal`). The SI's closed forms and the
reduced (Bessel) model are written with ``St_sa``; here they are converted, so all functions take
Table 1's St.

Model
-----
With ``k = pi St_sa rhat sin(phi)`` (phi = 2 pi f t) the SI gives the effective wind
``u_eff/U = (1 + k sin a, k cos a)`` and ``alpha_eff = asin((sin a + k) / |u_eff/U|)``. The blade
element moment is ``c_M_LE = a0 cos(theta) alpha_eff (|u_eff|/U)^2``, averaged over the span
``rhat in [1 - lhat, 1]`` and the cycle. The slope factor is ``(d cbar_M_LE / d alpha) / a0`` at
alpha = 0. Its derivative is analytic: ``d/da [alpha_eff |u|^2] = 1 + 2 k atan(k)`` at a = 0, so

    factor_full(St) = < cos(theta_m cos phi) (1 + 2 k atan k) >_{phi, rhat}.

Variants of the SI figure: ``no_cos`` drops cos(theta); ``geometric_aoa`` uses alpha instead of
alpha_eff (integrand ``cos(theta) (1 + k^2)``); ``no_wind`` drops (u_eff/U)^2 (integrand
``cos(theta) / (1 + k^2)``).

St = 0 exactly means gliding (f = 0, wings held at midstroke, theta = 0): every factor is 1 there.
For St -> 0+ the full model tends to ``J0(theta_m)`` instead: the jump from gliding to flapping the
paper discusses (it comes from the cos(theta) term, so ``no_cos`` has no jump).

Quadrature: Gauss-Legendre in rhat, the periodic trapezoid rule in phi (both converge
geometrically for these analytic integrands); both resolutions grow with the largest St asked
(the integrand's complex singularity approaches the real axis), and big grids are evaluated in
chunks, so memory stays bounded.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import j0, j1

DEFAULT_AMPLITUDE_RAD = math.pi / 6
DEFAULT_SPAN_RATIO = 0.25 / 0.313
VARIANTS = ('full', 'no_cos', 'geometric_aoa', 'no_wind')
Variant = Literal['full', 'no_cos', 'geometric_aoa', 'no_wind']

_N_SPAN = 16           # Gauss-Legendre nodes over the span
_PHASE_DECAY = 36.0    # trapezoid error ~ exp(-N d): N = 36/d points per period gives ~1e-15


def small_angle_strouhal(strouhal: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD) -> NDArray:
    """St_sa = 2 R theta_m f / U from Table 1's St = 2 R sin(theta_m) f / U."""
    theta = np.asarray(amplitude_rad, dtype=float)
    return np.asarray(strouhal, dtype=float) / np.sinc(theta / np.pi)   # theta/sin(theta), 1 at 0


def table_strouhal(small_angle_st: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD) -> NDArray:
    """Table 1's St from the small-angle St_sa (inverse of :func:`small_angle_strouhal`)."""
    theta = np.asarray(amplitude_rad, dtype=float)
    return np.asarray(small_angle_st, dtype=float) * np.sinc(theta / np.pi)


def _check(strouhal: NDArray, amplitude: NDArray, span_ratio: NDArray) -> None:
    if not np.all(np.isfinite(strouhal)) or np.any(strouhal < 0):
        raise ValueError('qsbe: strouhal must be finite and >= 0 (Table 1 St = 2 R sin(theta_m) f / U)')
    if not np.all(np.isfinite(amplitude)) or np.any(amplitude < 0) or np.any(amplitude >= np.pi / 2):
        raise ValueError('qsbe: amplitude_rad must be in [0, pi/2) radians (the paper uses pi/6)')
    if not np.all(np.isfinite(span_ratio)) or np.any(span_ratio <= 0) or np.any(span_ratio > 1):
        raise ValueError('qsbe: span_ratio lhat = l/R must be in (0, 1] (the paper: 0.25/0.313)')


@lru_cache(maxsize=8)
def _span_rule(n: int) -> tuple[NDArray, NDArray]:
    """Gauss-Legendre nodes x in (0, 1) (x = 0 at the tip) and weights summing to 1."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (1.0 - x) / 2.0, w / 2.0


@lru_cache(maxsize=32)
def _quarter_phase_rule(m: int) -> tuple[NDArray, NDArray]:
    """Trapezoid nodes on [0, pi/2] and weights (sum 1) equal to the periodic rule with 4m points
    for integrands even in sin(phi) and in cos(phi)."""
    phi = np.linspace(0.0, np.pi / 2, m + 1)
    w = np.full(m + 1, 1.0 / m)
    w[0] = w[-1] = 0.5 / m
    return phi, w


def _phase_points(st_sa_max: float) -> int:
    """Points per period so the trapezoid error is negligible: the integrand's nearest complex
    singularity (atan(k) at k = +-i) lies at Im(phi) = asinh(1 / (pi St_sa))."""
    if st_sa_max <= 0:
        return 16
    d = math.asinh(1.0 / (math.pi * st_sa_max))
    n = int(math.ceil(_PHASE_DECAY / d / 4.0)) * 4
    return int(min(max(n, 32), 4096))


def _span_points(st_sa_max: float, span_ratio_max: float, n_min: int) -> int:
    """Gauss-Legendre nodes for ~1e-14: error ~ rho^(-2n), rho the Bernstein ellipse through the
    nearest singularity rhat = i / (pi St_sa) of the span integrand (at sin(phi) = 1)."""
    if st_sa_max <= 0:
        return n_min
    half = span_ratio_max / 2.0
    z = complex(-(1.0 - half), 1.0 / (math.pi * st_sa_max)) / half
    w = (z * z - 1) ** 0.5
    rho = max(abs(z + w), abs(z - w))
    n = int(math.ceil(16.0 / (2.0 * math.log10(rho)))) if rho > 1 else 512
    return int(min(max(n, n_min), 512))


_CHUNK = 1 << 21       # integrand values evaluated at once (bounds memory for big grids / large St)


def _slope_kernel(k: NDArray, cos_theta: NDArray, variant: str) -> NDArray:
    if variant == 'full':
        return cos_theta * (1.0 + 2.0 * k * np.arctan(k))
    if variant == 'no_cos':
        return 1.0 + 2.0 * k * np.arctan(k)
    if variant == 'geometric_aoa':
        return cos_theta * (1.0 + k * k)
    if variant == 'no_wind':
        return cos_theta / (1.0 + k * k)
    raise ValueError(f'qsbe: unknown variant {variant!r}; use one of {VARIANTS}')


def _span_phase_mean(kernel, strouhal: ArrayLike, amplitude_rad: ArrayLike, span_ratio: ArrayLike,
                     n_phase: int | None, n_span: int) -> NDArray:
    """< kernel(k, cos(theta)) > over span and cycle, for kernels even in k (so a quarter period)."""
    st, th, lh = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (strouhal, amplitude_rad, span_ratio)))
    _check(st, th, lh)
    st_sa = small_angle_strouhal(st, th)
    top = float(st_sa.max(initial=0.0))
    n = n_phase if n_phase is not None else _phase_points(top)
    if n % 4:
        raise ValueError('qsbe: n_phase must be a multiple of 4')
    phi, wp = _quarter_phase_rule(n // 4)
    x, wr = _span_rule(_span_points(top, float(lh.max(initial=1.0)), n_span))
    sin_phi, cos_phi = np.sin(phi), np.cos(phi)
    flat_st, flat_th, flat_lh = st_sa.ravel(), th.ravel(), lh.ravel()
    out = np.empty(flat_st.size)
    step = max(1, _CHUNK // (phi.size * x.size))
    for i in range(0, flat_st.size, step):
        sl = slice(i, i + step)
        rhat = 1.0 - flat_lh[sl, None] * x                                    # (m, n_span)
        k = np.pi * (flat_st[sl, None] * rhat)[:, None, :] * sin_phi[:, None]  # (m, n_phase, n_span)
        cos_theta = np.cos(flat_th[sl, None] * cos_phi)[:, :, None]            # (m, n_phase, 1)
        out[sl] = (kernel(k, cos_theta) @ wr) @ wp
    return out.reshape(st.shape)


def slope_factor_full(strouhal: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD,
                      span_ratio: ArrayLike = DEFAULT_SPAN_RATIO, variant: Variant = 'full', *,
                      gliding_at_zero: bool = True, n_phase: int | None = None,
                      n_span: int = _N_SPAN) -> NDArray | float:
    """Full QSBE slope factor (d cbar_M_LE/d alpha at alpha = 0) / a0; inputs broadcast.

    ``strouhal`` is Table 1's St. ``variant`` is one of 'full', 'no_cos', 'geometric_aoa',
    'no_wind'. With ``gliding_at_zero`` St == 0 returns 1 (wings at midstroke); otherwise the
    St -> 0+ limit of the flapping integral. Returns a float for scalar inputs.
    """
    if variant not in VARIANTS:
        raise ValueError(f'qsbe: unknown variant {variant!r}; use one of {VARIANTS}')
    out = _span_phase_mean(lambda k, c: _slope_kernel(k, c, variant), strouhal, amplitude_rad,
                           span_ratio, n_phase, n_span)
    if gliding_at_zero:
        out = np.where(np.broadcast_to(np.asarray(strouhal, dtype=float), out.shape) == 0, 1.0, out)
    return float(out) if out.ndim == 0 else out


def reduced_coefficients(amplitude_rad: float = DEFAULT_AMPLITUDE_RAD, span_ratio: float = DEFAULT_SPAN_RATIO,
                         convention: Literal['table', 'small_angle'] = 'table') -> tuple[float, float]:
    """(c0, c2) of the reduced model factor = c0 + c2 St^2.

    c0 = J0(theta_m); with the small-angle St_sa, c2 = (2 pi^2/3)(lhat^2 - 3 lhat + 3) J1(theta_m)/theta_m
    (the paper's eq. 11: 0.93 and 3.95 for its rig). With ``convention='table'`` c2 is multiplied by
    (theta_m / sin theta_m)^2 so it applies to Table 1's St (4.33 for the paper's rig).
    """
    th = float(amplitude_rad)
    _check(np.zeros(1), np.asarray(th), np.asarray(float(span_ratio)))
    lh = float(span_ratio)
    j1_over = 0.5 if th == 0 else float(j1(th)) / th
    c2 = 2.0 * math.pi ** 2 / 3.0 * (lh * lh - 3.0 * lh + 3.0) * j1_over
    if convention == 'table':
        c2 *= float(small_angle_strouhal(1.0, th)) ** 2
    elif convention != 'small_angle':
        raise ValueError("qsbe: convention must be 'table' or 'small_angle'")
    return float(j0(th)), c2


REDUCED_CONVENTIONS = ('small_angle', 'as_plotted')


def slope_factor_reduced(strouhal: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD,
                         span_ratio: ArrayLike = DEFAULT_SPAN_RATIO, *,
                         gliding_at_zero: bool = True,
                         convention: Literal['small_angle', 'as_plotted'] = 'small_angle') -> NDArray | float:
    """Reduced (Bessel) model factor J0(theta_m) + (2 pi^2/3)(lhat^2-3 lhat+3) J1(theta_m)/theta_m St_sa^2.

    ``strouhal`` is Table 1's St. ``convention='small_angle'`` (default) converts it to St_sa
    before use (the model's own variable); ``'as_plotted'`` puts Table 1's St straight into the
    printed 0.93 + 3.95 St^2 as the paper's figure does. St == 0 gives 1 with
    ``gliding_at_zero`` (as :func:`slope_factor_full`). Inputs broadcast.
    """
    if convention not in REDUCED_CONVENTIONS:
        raise ValueError(f'qsbe: reduced convention must be one of {REDUCED_CONVENTIONS}, got {convention!r}')
    st, th, lh = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (strouhal, amplitude_rad, span_ratio)))
    _check(st, th, lh)
    st_sa = small_angle_strouhal(st, th) if convention == 'small_angle' else st
    safe = np.where(th == 0, 1.0, th)
    j1_over = np.where(th == 0, 0.5, j1(safe) / safe)
    out = j0(th) + 2.0 * np.pi ** 2 / 3.0 * (lh * lh - 3.0 * lh + 3.0) * j1_over * st_sa ** 2
    if gliding_at_zero:
        out = np.where(st == 0, 1.0, out)
    return float(out) if out.ndim == 0 else out


def mean_effective_wind_ratio(strouhal: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD,
                              span_ratio: ArrayLike = DEFAULT_SPAN_RATIO,
                              kind: Literal['rms', 'mean'] = 'rms') -> NDArray | float:
    """u_eff / U averaged over span and cycle at alpha = 0.

    ``kind='rms'``: sqrt(<|u_eff|^2>)/U = sqrt(1 + pi^2/6 (lhat^2 - 3 lhat + 3) St_sa^2), the paper's
    closed form (eq. 12; it is the RMS, and exact for every alpha). ``kind='mean'``: <|u_eff|>/U by
    quadrature, slightly below the RMS.
    """
    if kind == 'rms':
        st, th, lh = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (strouhal, amplitude_rad, span_ratio)))
        _check(st, th, lh)
        st_sa = small_angle_strouhal(st, th)
        out = np.sqrt(1.0 + np.pi ** 2 / 6.0 * (lh * lh - 3.0 * lh + 3.0) * st_sa ** 2)
    elif kind == 'mean':
        out = _span_phase_mean(lambda k, c: np.sqrt(1.0 + k * k), strouhal, amplitude_rad, span_ratio,
                               None, _N_SPAN)
    else:
        raise ValueError("qsbe: kind must be 'rms' or 'mean'")
    return float(out) if np.ndim(out) == 0 else out


def cycle_mean_moment(alpha_rad: ArrayLike, strouhal: ArrayLike, amplitude_rad: ArrayLike = DEFAULT_AMPLITUDE_RAD,
                      span_ratio: ArrayLike = DEFAULT_SPAN_RATIO, variant: Variant = 'full', *,
                      n_phase: int = 256, n_span: int = _N_SPAN) -> NDArray | float:
    """cbar_M_LE / a0 at geometric angle of attack ``alpha_rad`` (the SI's vector formulas).

    Not symmetric in phase for alpha != 0, so the full period is integrated. St == 0 is the
    gliding case (theta = 0, alpha_eff = alpha). Inputs broadcast.
    """
    if variant not in VARIANTS:
        raise ValueError(f'qsbe: unknown variant {variant!r}; use one of {VARIANTS}')
    a, st, th, lh = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                          for v in (alpha_rad, strouhal, amplitude_rad, span_ratio)))
    _check(st, th, lh)
    st_sa = small_angle_strouhal(st, th)
    phi = 2.0 * np.pi * np.arange(n_phase) / n_phase
    x, wr = _span_rule(n_span)
    rhat = 1.0 - lh[..., None] * x
    k = np.pi * (st_sa[..., None] * rhat)[..., None, :] * np.sin(phi)[:, None]
    flapping = (st > 0)[..., None, None]
    theta = np.where(flapping, th[..., None, None] * np.cos(phi)[:, None], 0.0)
    sa, ca = np.sin(a)[..., None, None], np.cos(a)[..., None, None]
    ux, un = 1.0 + k * sa, k * ca                  # u_eff / U in (chordwise-freestream, normal) axes
    speed2 = ux * ux + un * un
    cross = ux * sa + un * ca                      # u_eff x c with c = (-cos a, sin a): sin a + k
    alpha_eff = np.arcsin(np.clip(cross / np.sqrt(speed2), -1.0, 1.0))
    cos_t = np.cos(theta)
    if variant == 'no_cos':
        cos_t = np.ones_like(cos_t)
    aoa = a[..., None, None] * np.ones_like(k) if variant == 'geometric_aoa' else alpha_eff
    wind = np.ones_like(speed2) if variant == 'no_wind' else speed2
    values = cos_t * aoa * wind
    out = np.einsum('...pr,r->...', values, wr) / n_phase
    return float(out) if out.ndim == 0 else out
