"""Phase calibration from data: where the true top of stroke is on the controller's count.

The motor reports phase 0 (a /motor/wingbeat stamp) where its step count passes
``galil.top_counts``; a stepper has no encoder, so whether that is the wing's top of stroke is
calibrated, not assumed. In a wind-off flapping trial the body-z load is phase-locked to the
stroke and, for rigid wings in still air, has two parts whose shapes follow from the kinematics
``theta(phi)`` alone (flap_common.kinematics; derivatives are with respect to the phase):

- the wings' inertia, ``-2 m r_cm (d^2/dt^2) sin(theta) = A_i I(phi)`` with
  ``I = -(sin theta)''`` and ``A_i = 2 m r_cm omega^2 > 0``;
- the quasi-steady drag of the plates moving through still air (normal to the wing, against its
  velocity, projected on z): ``A_a D(phi)`` with ``D = -theta' |theta'| cos(theta)`` and
  ``A_a >= 0`` (rho, C_D at 90 deg and the span integral of r^2 c).

Both are odd in the harmonics of the wingbeat (the drive's vibration is not, and is ignored), so
the fit uses the harmonics 1, 3, 5 of Fz. The drag is 90 deg out of phase with the inertia in the
first harmonic, so the first harmonic alone cannot tell an offset from a drag; the third and the
fifth can (their shapes differ), which is why the fit is not a plain first-harmonic phase.

Per wingbeat k (between two wingbeat stamps, phase linear in time: ``phi_rep``) the complex
coefficients ``c_n = 2 <Fz exp(-i n phi_rep)>`` are formed; their mean over the wingbeats and its
standard error (the beat-to-beat scatter) are what the model fits, by weighted least squares
over (A_i, A_a, delta) with ``c_n = (A_i I_n + A_a D_n) exp(-i n delta)``: the true top of stroke
comes ``delta`` after the reported one (``phi_true = phi_rep - delta``). The amplitudes are linear
and solved in closed form at each delta (variable projection); delta is scanned over the circle,
refined, and its standard error comes from the Jacobian at the optimum. A_i > 0 picks the branch
(delta and delta + 180 deg differ only by the sign of the odd harmonics).

Applying it: the Galil backend's phase is ``2 pi (counts - top_counts) / counts_per_wingbeat``,
so the new ``top_counts = top_counts + delta / 360 * counts_per_wingbeat`` (mod one wingbeat)
makes the reported phase the true one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Optional, Sequence

import numpy as np

from flap_common.kinematics import theta_of_phase
from flap_common.rig import Rig

PHASE_CALIBRATION_PREFIX = 'phasecal-'   # the trial id of a plan's phase_calibration step
HARMONICS = (1, 3, 5)
MIN_WINGBEATS = 4
LOST_STEP_TOL_DEG = 2.0       # an offset that moves more than this between trials is flagged
_N_TEMPLATE = 4096


@dataclass(frozen=True)
class PhaseFit:
    """The offset of one or more wingbeats' load from the kinematics, and how well it is known."""

    offset_deg: float               # true top of stroke comes this much phase after the reported
    se_deg: float
    inertia_amp_n: float            # A_i
    drag_amp_n: float               # A_a
    n_wingbeats: int
    chi2_per_dof: float
    trial_ids: tuple[str, ...] = ()

    def top_counts(self, counts_per_wingbeat: float, current_top_counts: float = 0.0) -> float:
        """The ``galil.top_counts`` that makes the reported phase the true one."""
        if not (counts_per_wingbeat > 0 and math.isfinite(counts_per_wingbeat)):
            raise ValueError(f'counts per wingbeat must be > 0, got {counts_per_wingbeat!r}')
        return (current_top_counts + self.offset_deg / 360.0 * counts_per_wingbeat) % counts_per_wingbeat

    def report(self, counts_per_wingbeat: float, current_top_counts: float = 0.0) -> str:
        top = self.top_counts(counts_per_wingbeat, current_top_counts)
        lines = [f'phase calibration from {self.n_wingbeats} wind-off wingbeats '
                 f'({", ".join(self.trial_ids) or "?"}):',
                 f'phase offset: {self.offset_deg:.2f} +- {self.se_deg:.2f} deg '
                 '(the true top of stroke comes this much phase after the reported one)',
                 f'  inertia amplitude {self.inertia_amp_n:.4g} N, still-air drag amplitude '
                 f'{self.drag_amp_n:.4g} N, chi2/dof {self.chi2_per_dof:.3g}']
        if self.drag_amp_n < 0:
            lines.append('  WARNING: the fitted drag is negative (not physical): check the kinematics '
                         'model (--kinematics) and that the trial was wind-off with the wings on')
        lines += [f'rig file line (counts per wingbeat {counts_per_wingbeat:g}, from top_counts '
                  f'{current_top_counts:g}):', f'galil.top_counts: {round(top)}']
        return '\n'.join(lines)


@lru_cache(maxsize=16)
def templates(amplitude_rad: float, kinematics: str, n: int = _N_TEMPLATE) -> tuple[np.ndarray, np.ndarray]:
    """(I_n, D_n): the complex harmonics (HARMONICS) of the inertia and drag shapes."""
    phi = np.arange(n) * (2 * np.pi / n)
    h = 2 * np.pi / n
    s = np.sin(theta_of_phase(phi, amplitude_rad, kinematics))
    th = theta_of_phase(phi, amplitude_rad, kinematics)
    # periodic central differences on a fine grid
    s2 = (np.roll(s, -1) - 2 * s + np.roll(s, 1)) / (h * h)
    d1 = (np.roll(th, -1) - np.roll(th, 1)) / (2 * h)
    inertia = -s2
    drag = -d1 * np.abs(d1) * np.cos(th)
    return _harmonics(phi, inertia), _harmonics(phi, drag)


def _harmonics(phi: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.array([2 * np.mean(x * np.exp(-1j * k * phi)) for k in HARMONICS])


def wingbeat_harmonics(t_ns: np.ndarray, fz: np.ndarray, wingbeat_ns: np.ndarray,
                       min_samples: int = 16) -> np.ndarray:
    """(k, len(HARMONICS)) complex harmonics of ``fz`` per complete wingbeat, at the phase the
    wingbeat stamps report (0 at each stamp, linear in time between two)."""
    t = np.asarray(t_ns, dtype=np.int64)
    wb = np.asarray(wingbeat_ns, dtype=np.int64)
    out = []
    for a, b in zip(wb[:-1], wb[1:]):
        i0, i1 = np.searchsorted(t, a, 'left'), np.searchsorted(t, b, 'left')
        if i1 - i0 < min_samples or b <= a:
            continue
        phi = 2 * np.pi * (t[i0:i1] - a) / float(b - a)
        x = fz[i0:i1]
        # the samples are uniform in time, i.e. in phi: a plain mean is the Fourier integral
        out.append([2 * np.mean(x * np.exp(-1j * k * phi)) for k in HARMONICS])
    return np.array(out, dtype=complex).reshape(-1, len(HARMONICS))


def _design(delta: float, ti: np.ndarray, td: np.ndarray) -> np.ndarray:
    rot = np.exp(-1j * np.array(HARMONICS) * delta)
    a, b = ti * rot, td * rot
    return np.column_stack([np.concatenate([a.real, a.imag]), np.concatenate([b.real, b.imag])])


def _solve(delta: float, y: np.ndarray, w: np.ndarray, ti, td) -> tuple[float, np.ndarray]:
    cost, amp = _scan(np.array([delta]), y, w, ti, td)
    return float(cost[0]), amp[0]


def _scan(deltas: np.ndarray, y: np.ndarray, w: np.ndarray, ti, td) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least-squares cost and amplitudes (A_i, A_a) at each offset, all at once."""
    rot = np.exp(-1j * np.outer(deltas, HARMONICS))                  # (m, h)
    a, b = ti * rot, td * rot
    x = np.stack([np.concatenate([a.real, a.imag], axis=1),
                  np.concatenate([b.real, b.imag], axis=1)], axis=2) * w[None, :, None]   # (m, 2h, 2)
    yw = y * w
    xtx = np.einsum('mki,mkj->mij', x, x)
    xty = np.einsum('mki,k->mi', x, yw)
    amp = np.linalg.solve(xtx, xty[..., None])[..., 0]
    r = yw[None, :] - np.einsum('mki,mi->mk', x, amp)
    return np.einsum('mk,mk->m', r, r), amp


def fit_offset(beats: np.ndarray, amplitude_rad: float, kinematics: str = 'fourbar',
               trial_ids: Sequence[str] = ()) -> PhaseFit:
    """Fit the offset to per-wingbeat harmonics (``wingbeat_harmonics``, several trials stacked)."""
    from scipy.optimize import minimize_scalar
    beats = np.asarray(beats, dtype=complex).reshape(-1, len(HARMONICS))
    k = beats.shape[0]
    if k < MIN_WINGBEATS:
        raise ValueError(f'phase calibration needs at least {MIN_WINGBEATS} complete wingbeats of a '
                         f'wind-off flapping trial, got {k}: record a longer trial')
    mean = beats.mean(axis=0)
    se = np.concatenate([beats.real.std(axis=0, ddof=1), beats.imag.std(axis=0, ddof=1)]) / math.sqrt(k)
    y = np.concatenate([mean.real, mean.imag])
    # the weights: the beat-to-beat scatter, floored so a noiseless input still has a scale
    se = np.maximum(se, 1e-6 * max(1e-12, float(np.abs(mean).max())))
    w = 1.0 / se
    ti, td = templates(amplitude_rad, kinematics)
    grid = np.linspace(-np.pi, np.pi, 721)[:-1]
    cost_grid, amp_grid = _scan(grid, y, w, ti, td)
    costs = np.where(amp_grid[:, 0] > 0, cost_grid, np.inf)
    j = int(np.argmin(costs))
    if not np.isfinite(costs[j]):
        raise ValueError('phase calibration: no offset gives a positive inertia load: is this a '
                         'flapping trial with the wings on?')
    step = grid[1] - grid[0]
    res = minimize_scalar(lambda d: _solve(d, y, w, ti, td)[0], bounds=(grid[j] - step, grid[j] + step),
                          method='bounded', options={'xatol': 1e-9})
    delta = float(res.x)
    cost, amp = _solve(delta, y, w, ti, td)
    # SE from the Jacobian of the weighted residuals in (A_i, A_a, delta)
    eps = 1e-6
    d_model = (_design(delta + eps, ti, td) @ amp - _design(delta - eps, ti, td) @ amp) / (2 * eps)
    jac = np.column_stack([_design(delta, ti, td), d_model]) * w[:, None]
    dof = max(1, y.size - 3)
    chi2 = cost / dof
    try:
        cov = np.linalg.inv(jac.T @ jac) * max(1.0, chi2)   # a model error inflates, never shrinks
        se_delta = math.sqrt(max(0.0, cov[2, 2]))
    except np.linalg.LinAlgError:
        se_delta = math.inf
    off = math.degrees(math.atan2(math.sin(delta), math.cos(delta)))
    return PhaseFit(off, math.degrees(se_delta), float(amp[0]), float(amp[1]), k, chi2, tuple(trial_ids))


def is_calibration_trial(spec) -> bool:
    """A wind-off flapping trial with the wings on: the only ones whose load is the stroke's."""
    return spec.wind_speed_mps == 0 and spec.frequency_hz > 0 and spec.wings_attached


def window_harmonics(win, rig: Optional[Rig] = None) -> np.ndarray:
    """Per-wingbeat harmonics of body-z force of one TrialWindow."""
    from .reduction import to_body
    rig = rig or win.rig
    if win.problem or win.wrench.shape[0] == 0 or win.wingbeat_ns.size < 2:
        return np.empty((0, len(HARMONICS)), dtype=complex)
    body = to_body(win.wrench, rig)
    return wingbeat_harmonics(win.t_ns, body[:, 2], win.wingbeat_ns)


def trial_offset(win, rig: Optional[Rig] = None, kinematics: str = 'fourbar') -> dict[str, float]:
    """TrialRow fields ``phase_offset_deg``/``phase_offset_se_deg`` of one window ({} when it is
    not a wind-off flapping trial with wings or has too few wingbeats to fit)."""
    if not is_calibration_trial(win.spec):
        return {}
    r = rig or win.rig
    try:
        fit = fit_offset(window_harmonics(win, r), r.amplitude_rad, kinematics)
    except ValueError:
        return {}
    return {'phase_offset_deg': fit.offset_deg, 'phase_offset_se_deg': fit.se_deg}


def row_lost_step_notes(rows: Iterable, tolerance_deg: float = LOST_STEP_TOL_DEG) -> list[str]:
    """lost_step_notes over TrialRows (in recording order) that carry a phase offset."""
    fits = [PhaseFit(r.phase_offset_deg, r.phase_offset_se_deg, math.nan, math.nan, 0, math.nan,
                     (r.trial_id,))
            for r in sorted(rows, key=lambda r: r.start_ns)
            if r.valid and math.isfinite(getattr(r, 'phase_offset_deg', math.nan))]
    return lost_step_notes(fits, tolerance_deg)


def calibrate(windows: Iterable, rig: Optional[Rig] = None, kinematics: str = 'fourbar',
              tolerance_deg: float = LOST_STEP_TOL_DEG) -> tuple[Optional[PhaseFit], list[PhaseFit], list[str]]:
    """(calibration fit, per-trial fits, notes) over the wind-off flapping trials of TrialWindows.

    The calibration fit pools the trials tagged by the plan's ``phase_calibration`` step (trial id
    starting with PHASE_CALIBRATION_PREFIX) when there are any, else every wind-off flapping
    trial. A note flags lost steps: per-trial offsets that differ by more than ``tolerance_deg`` (and
    by more than three of their combined standard errors), naming the trials.
    """
    per: list[PhaseFit] = []
    pooled: list[tuple[str, np.ndarray]] = []
    notes: list[str] = []
    amp = None
    for win in windows:
        if not is_calibration_trial(win.spec):
            continue
        r = rig or win.rig
        amp = r.amplitude_rad
        beats = window_harmonics(win, r)
        tid = win.spec.trial_id
        try:
            per.append(fit_offset(beats, amp, kinematics, (tid,)))
        except ValueError as exc:
            notes.append(f'trial {tid!r}: {exc}')
            continue
        pooled.append((tid, beats))
    notes += lost_step_notes(per, tolerance_deg)
    tagged = [p for p in pooled if p[0].startswith(PHASE_CALIBRATION_PREFIX)]
    use = tagged or pooled
    if not use:
        return None, per, notes
    # the pooled fit assumes one offset: with lost steps it is the average and the note says so
    return fit_offset(np.concatenate([b for _, b in use]), amp, kinematics, [t for t, _ in use]), per, notes


def lost_step_notes(fits: Sequence[PhaseFit], tolerance_deg: float = LOST_STEP_TOL_DEG) -> list[str]:
    """Warnings for offsets that moved between consecutive trials (a stepper has no encoder)."""
    out = []
    for a, b in zip(fits[:-1], fits[1:]):
        d = (b.offset_deg - a.offset_deg + 180.0) % 360.0 - 180.0
        se = math.hypot(a.se_deg, b.se_deg)
        if abs(d) > tolerance_deg and abs(d) > 3 * se:
            out.append(f'LOST STEPS? the phase offset moved by {d:+.2f} deg (+- {se:.2f}) between trial '
                       f'{a.trial_ids[0]!r} ({a.offset_deg:.2f} deg) and {b.trial_ids[0]!r} '
                       f'({b.offset_deg:.2f} deg): the open-loop stepper has no encoder, so the wingbeat '
                       'phase of the later trials is off; re-home and recalibrate galil.top_counts')
    return out
