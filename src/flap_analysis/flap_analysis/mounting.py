"""Sensor mounting from a wind-off pitch sweep: fit ``sensor_rpy_rad`` (no lab script does this).

With the fan off and the wings parked, the only load that changes with the body pitch alpha is
gravity. In body axes (x to the leading edge, z up, alpha nose-up) the payload's weight W is
``F_b = W (-sin a, 0, -cos a)``: it stays in the body x-z plane and rotates with alpha; its
moment about the sensor is ``T_b = r x F_b`` for the payload's centre of mass r. The cell sees
``F_s = R^T F_b + o_F``, ``T_s = R^T T_b + o_T`` with R = Rz(yaw) Ry(pitch) Rx(roll) and constant
offsets o (whatever the tare left: one tare at the first angle, or none, gives the same fit).

Least squares over (roll, pitch, yaw, W, r) with the offsets eliminated by centring data and
model across the angles; torques enter divided by ``torque_scale_m`` so both are in newtons.
The start is closed-form: regressing F_s on (sin a, cos a, 1) gives -W R^T e_x and -W R^T e_z.
Over +-16 deg, body x (the sin a term) is pinned far better than the roll about it (the cos a
term and the torques), which the reported standard errors show.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from flap_common.rig import rotation_rpy


@dataclass(frozen=True)
class MountingFit:
    rpy_rad: tuple[float, float, float]
    rpy_se_rad: tuple[float, float, float]
    weight_n: float
    com_m: tuple[float, float, float]
    rms_force_n: float
    rms_torque_nm: float
    n_angles: int

    def yaml_line(self) -> str:
        r, p, y = self.rpy_rad
        return f'sensor_rpy_rad: [{r:.6f}, {p:.6f}, {y:.6f}]   # roll, pitch, yaw [rad], from flap-analyze --mounting'

    def report(self) -> str:
        deg = [math.degrees(v) for v in self.rpy_rad]
        se = [math.degrees(v) for v in self.rpy_se_rad]
        return '\n'.join([
            f'sensor mounting from {self.n_angles} wind-off angles (R = Rz(yaw) Ry(pitch) Rx(roll), F_body = R F_sensor):',
            f'  roll  {deg[0]:+9.3f} +- {se[0]:.3f} deg',
            f'  pitch {deg[1]:+9.3f} +- {se[1]:.3f} deg',
            f'  yaw   {deg[2]:+9.3f} +- {se[2]:.3f} deg',
            f'  payload weight {self.weight_n:.4g} N, centre of mass in body axes '
            f'({self.com_m[0]:+.4f}, {self.com_m[1]:+.4f}, {self.com_m[2]:+.4f}) m',
            f'  residual RMS: force {self.rms_force_n:.3g} N, torque {self.rms_torque_nm:.3g} N m',
            'rig.yaml line:',
            f'  {self.yaml_line()}'])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def rpy_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


def gravity_body(alpha: np.ndarray, weight: float) -> np.ndarray:
    """(n, 3) weight of the payload in body axes at nose-up pitch ``alpha``."""
    return weight * np.stack([-np.sin(alpha), np.zeros_like(alpha), -np.cos(alpha)], axis=1)


def model(params: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(n, 6) sensor-frame wrench (before offsets) for (roll, pitch, yaw, W, rx, ry, rz)."""
    r = rotation_rpy(*params[:3])
    fb = gravity_body(alpha, params[3])
    tb = np.cross(params[4:7], fb)
    return np.concatenate([fb @ r, tb @ r], axis=1)     # row-wise R^T v


def _initial(alpha: np.ndarray, fs: np.ndarray, ts: np.ndarray) -> np.ndarray:
    design = np.column_stack([np.sin(alpha), np.cos(alpha), np.ones_like(alpha)])
    coef, *_ = np.linalg.lstsq(design, fs, rcond=None)
    a_vec, b_vec = coef[0], coef[1]
    weight = float(np.linalg.norm(a_vec))
    x_s = -a_vec / weight
    z_s = -b_vec - np.dot(-b_vec, x_s) * x_s
    if np.linalg.norm(z_s) < 1e-9 * weight:      # curvature unresolved: any z normal to x
        z_s = np.cross(x_s, [0.0, 1.0, 0.0] if abs(x_s[1]) < 0.9 else [1.0, 0.0, 0.0])
    z_s /= np.linalg.norm(z_s)
    y_s = np.cross(z_s, x_s)
    rt = np.column_stack([x_s, y_s, z_s])       # R^T: columns are the body axes in sensor axes
    rpy = rpy_from_matrix(rt.T)
    # centre of mass: linear least squares given R and W
    fb = gravity_body(alpha, weight)
    tb = (ts - ts.mean(0)) @ rt.T
    # r x F = -F x r = -[F]x r  -> stack rows
    rows, rhs = [], []
    fbc = fb - fb.mean(0)
    for f, t in zip(fbc, tb):
        skew = np.array([[0, -f[2], f[1]], [f[2], 0, -f[0]], [-f[1], f[0], 0]])
        rows.append(-skew)
        rhs.append(t)
    com, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return np.array([*rpy, weight, *com])


def fit_mounting(alpha_rad: Sequence[float], wrench_sensor: np.ndarray,
                 torque_scale_m: float = 0.1) -> MountingFit:
    """Fit the mounting to per-angle mean sensor wrenches (n, 6) at body pitches ``alpha_rad``."""
    alpha = np.asarray(alpha_rad, dtype=float)
    w = np.asarray(wrench_sensor, dtype=float)
    if w.ndim != 2 or w.shape != (alpha.size, 6):
        raise ValueError(f'mounting: need one 6-component mean wrench per angle, got {w.shape} for {alpha.size} angles')
    keep = np.isfinite(alpha) & np.all(np.isfinite(w), axis=1)
    alpha, w = alpha[keep], w[keep]
    if alpha.size < 5 or np.ptp(alpha) < math.radians(4):
        raise ValueError(f'mounting: need at least 5 wind-off angles spanning >= 4 deg, got {alpha.size} '
                         f'spanning {math.degrees(float(np.ptp(alpha))) if alpha.size else 0:.1f} deg; '
                         'run plans/mounting.yaml (fan off, wings parked, 49 angles)')
    fs, ts = w[:, :3], w[:, 3:]
    data = np.concatenate([fs - fs.mean(0), (ts - ts.mean(0)) / torque_scale_m], axis=1)

    def resid(p: np.ndarray) -> np.ndarray:
        m = model(p, alpha)
        m = m - m.mean(0)
        m[:, 3:] /= torque_scale_m
        return (m - data).ravel()

    p0 = _initial(alpha, fs, ts)
    sol = least_squares(resid, p0, x_scale='jac', method='lm', max_nfev=20000)
    p = sol.x
    if p[3] < 0:     # W < 0 is the same as pitch + 180 deg with W > 0: report the physical one
        r = rotation_rpy(*p[:3]) @ np.diag([-1.0, 1.0, -1.0])
        p = np.array([*rpy_from_matrix(r), -p[3], *p[4:]])
        sol = least_squares(resid, p, x_scale='jac', method='lm', max_nfev=20000)
        p = sol.x
    res = sol.fun.reshape(-1, 6)
    dof = max(res.size - p.size, 1)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        se = np.sqrt(np.clip(np.diag(cov)[:3], 0, None))
    except np.linalg.LinAlgError:
        se = np.full(3, math.nan)
    rpy = tuple(_wrap(float(v)) for v in rpy_from_matrix(rotation_rpy(*p[:3])))
    return MountingFit(rpy_rad=rpy, rpy_se_rad=tuple(float(v) for v in se), weight_n=float(p[3]),
                       com_m=(float(p[4]), float(p[5]), float(p[6])),
                       rms_force_n=float(np.sqrt(np.mean(res[:, :3] ** 2))),
                       rms_torque_nm=float(np.sqrt(np.mean(res[:, 3:] ** 2))) * torque_scale_m,
                       n_angles=int(alpha.size))


def wind_off_means(windows) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(alpha, (n, 6) mean sensor wrenches, notes) from the wind-off still trials of TrialWindows.

    A trial counts when its spec has U = 0 and f = 0 and it holds samples; several trials at
    one angle are averaged.
    """
    by_angle: dict[float, list[np.ndarray]] = {}
    notes: list[str] = []
    for win in windows:
        spec = win.spec
        if spec.wind_speed_mps != 0 or spec.frequency_hz != 0:
            continue
        if win.problem or win.wrench.shape[0] == 0 or not np.all(np.isfinite(win.wrench)):
            notes.append(f'trial {spec.trial_id!r}: no usable samples, left out of the mounting fit')
            continue
        by_angle.setdefault(round(float(spec.pitch_rad), 9), []).append(win.wrench.mean(axis=0))
    alphas = sorted(by_angle)
    means = np.array([np.mean(by_angle[a], axis=0) for a in alphas]).reshape(-1, 6)
    return np.array(alphas), means, notes
