"""Gravity/mounting model in place of a wind-off tare at every angle (issue 27, tare.when model).

A plan with ``tare: {when: model}`` tares once per set, always at the rig configuration's
reference angle, so a trial at alpha still carries the change of the payload's weight
between alpha and that angle. The configuration's wind-off still sweep (U = 0, f = 0: the
only load that changes with alpha is gravity) is fitted with the model of
``flap-analyze --mounting`` (mounting.fit_mounting: a rotation, a weight and a centre of mass;
offsets eliminated by centring), and the model's reading at each trial's alpha,

    g(alpha) = model(alpha) - mean over the sweep(model) + mean over the sweep(data),

is subtracted from the mean body wrench of every trial of that configuration (wind-off rows
too, so a later ``--subtract-wind-off`` removes only the wings' inertia bias), and the
coefficients of the wind-on trials are formed again at their own q.

The assumption is checked on the night's own data: at every angle of the still sweep, the
model is fitted without that angle and its prediction compared with the angle's reading
(what a tare there would have read). Those leave-one-out residuals, and the fit's own, are
reported; a leave-one-out torque residual above ``check_torque_nm`` is named as a problem.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable, Optional

import numpy as np

from flap_common.rig import Rig

from .mounting import MountingFit, fit_mounting, model
from .records import TrialRow
from .reduction import coefficients

WRENCH = ('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm')
CHECK_TORQUE_NM = 5.0e-4     # the noise model's per-trial offset scatter (flap-plan --compare)


@dataclass(frozen=True)
class GravityModel:
    """A fitted gravity model of one rig configuration and its checks."""
    body_config: str
    wings_attached: bool
    fit: MountingFit
    offset: np.ndarray               # (6,) constant: mean(data) - mean(model) over the sweep
    loo_residual: np.ndarray         # (n, 6) reading - leave-one-out prediction per still angle
    alpha_rad: np.ndarray

    def predict(self, alpha_rad: float) -> np.ndarray:
        """(6,) wrench the model expects at ``alpha_rad`` (what a tare there would read)."""
        return _predict(self.fit, np.array([alpha_rad]))[0] + self.offset

    def check_text(self) -> str:
        loo = self.loo_residual
        t_max = float(np.max(np.abs(loo[:, 4]))) if loo.size else math.nan
        i = int(np.argmax(np.abs(loo[:, 4]))) if loo.size else 0
        return (f'gravity model {self.body_config} {"wings" if self.wings_attached else "body-only"}: '
                f'{self.fit.n_angles} wind-off still angles, weight {self.fit.weight_n:.4g} N; residual RMS '
                f'force {self.fit.rms_force_n:.2g} N, torque {self.fit.rms_torque_nm:.2g} N m; '
                f'leave-one-out (a tare at each angle against the model): RMS force '
                f'{_rms(loo[:, :3]):.2g} N, torque {_rms(loo[:, 3:]):.2g} N m, largest pitch-moment '
                f'{t_max:.2g} N m at {math.degrees(float(self.alpha_rad[i])) if loo.size else math.nan:+.1f} deg')


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a ** 2))) if a.size else math.nan


def _params(fit: MountingFit) -> np.ndarray:
    return np.array([*fit.rpy_rad, fit.weight_n, *fit.com_m])


def _predict(fit: MountingFit, alpha: np.ndarray) -> np.ndarray:
    return model(_params(fit), alpha)


def fit_gravity(body_config: str, wings: bool, alpha: np.ndarray, means: np.ndarray,
                leave_one_out: bool = True) -> GravityModel:
    """Fit the model on (alpha, (n, 6) mean body wrenches) of a wind-off still sweep."""
    fit = fit_mounting(alpha, means)
    offset = means.mean(axis=0) - _predict(fit, alpha).mean(axis=0)
    loo = np.full_like(means, np.nan)
    if leave_one_out and alpha.size > 5:
        for i in range(alpha.size):
            keep = np.arange(alpha.size) != i
            try:
                f_i = fit_mounting(alpha[keep], means[keep])
            except ValueError:
                continue
            off_i = means[keep].mean(axis=0) - _predict(f_i, alpha[keep]).mean(axis=0)
            loo[i] = means[i] - (_predict(f_i, alpha[i:i + 1])[0] + off_i)
    loo = loo[np.all(np.isfinite(loo), axis=1)]
    return GravityModel(body_config, wings, fit, offset, loo, alpha)


def _wrench(row: TrialRow) -> np.ndarray:
    return np.array([getattr(row, k) for k in WRENCH], dtype=float)


def subtract_gravity_model(rows: Iterable[TrialRow], rig: Rig, check_torque_nm: float = CHECK_TORQUE_NM,
                           models: Optional[dict] = None) -> tuple[list[TrialRow], list[str], list[str]]:
    """Rows with their configuration's gravity model subtracted; (rows, notes, problems).

    ``notes`` carry each model's fit and leave-one-out check; ``problems`` name a configuration
    without a usable still sweep (its rows are kept as they are) and a check beyond
    ``check_torque_nm``. ``models``, when given, receives the GravityModel per (body, wings).
    """
    rows = list(rows)
    sweeps: dict[tuple, dict[float, list[np.ndarray]]] = {}
    for r in rows:
        w = _wrench(r)
        if r.valid and r.wind_off and r.frequency_hz == 0 and np.all(np.isfinite(w)):
            sweeps.setdefault((r.body_config, r.wings_attached), {}).setdefault(
                round(float(r.pitch_rad), 9), []).append(w)
    fitted: dict[tuple, GravityModel] = {}
    notes: list[str] = []
    problems: list[str] = []
    for key in sorted({(r.body_config, r.wings_attached) for r in rows if r.valid}):
        name = f'{key[0]} {"wings" if key[1] else "body-only"}'
        by_angle = sweeps.get(key, {})
        alpha = np.array(sorted(by_angle))
        means = np.array([np.mean(by_angle[a], axis=0) for a in alpha]).reshape(-1, 6)
        try:
            gm = fit_gravity(key[0], key[1], alpha, means)
        except ValueError as exc:
            problems.append(f'gravity model {name}: {exc}; its trials are kept without a gravity subtraction')
            continue
        fitted[key] = gm
        notes.append(gm.check_text())
        loo_t = gm.loo_residual[:, 3:]
        if loo_t.size and float(np.max(np.abs(loo_t))) > check_torque_nm:
            problems.append(f'gravity model {name}: a wind-off angle is off the model by '
                            f'{float(np.max(np.abs(loo_t))):.2g} N m (more than {check_torque_nm:g}): the mount is '
                            'not rigid or the drift is large; tare at every angle (tare.when: new_angle)')
    if models is not None:
        models.update(fitted)
    out = []
    for r in rows:
        gm = fitted.get((r.body_config, r.wings_attached))
        w = _wrench(r)
        if gm is None or not r.valid or not np.all(np.isfinite(w)):
            out.append(r)
            continue
        wb = w - gm.predict(float(r.pitch_rad))
        msg = '; '.join(x for x in (r.message, 'gravity model subtracted') if x)
        fields = dict(zip(WRENCH, (float(v) for v in wb)))
        if not r.wind_off:
            c = coefficients(wb, r.pitch_rad, r.wind_speed_mps, r.air_density_kgpm3, rig)
            fields.update(cl=float(c['cl'][0]), cd=float(c['cd'][0]), cm_le=float(c['cm_le'][0]),
                          cn=float(c['cn'][0]))
        out.append(replace(r, message=msg, **fields))
    return out, notes, problems
