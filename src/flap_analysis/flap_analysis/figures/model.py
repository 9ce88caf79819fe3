"""Model-only figures of the QSBE model (flap-qsbe --figures DIR), after the paper's figures."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flap_common.kinematics import theta_fourbar, theta_sinusoid
from flap_common.rig import Rig

from .. import qsbe
from ._common import BIO_ST, ST_LABEL, finish, plt, shade_bio_band

AMPLITUDES_DEG = (10, 20, 30, 45, 60)


def plot_stiffness_scaling(path: Path, rig: Rig) -> Path:
    """Fig. stiffness_scaling: the flapping factor (reduced model, eq. amp_scale) vs St for several
    amplitudes, and vs the amplitude across the biological St band; full model dotted."""
    st = np.linspace(0.0, 0.6, 241)
    exp_deg = math.degrees(rig.amplitude_rad)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    shade_bio_band(ax1)
    cmap = plt.get_cmap('viridis')
    for i, a in enumerate(AMPLITUDES_DEG):
        th = math.radians(a)
        red = np.asarray(qsbe.slope_factor_reduced(st, th, rig.span_ratio, gliding_at_zero=False))
        ax1.plot(st, red, '-', color=cmap(i / (len(AMPLITUDES_DEG) - 1)), lw=2.2 if abs(a - exp_deg) < 1e-6 else 1.2,
                 label=f'theta_m = {a} deg' + (' (this rig)' if abs(a - exp_deg) < 1e-6 else ''))
    full = np.asarray(qsbe.slope_factor_full(st, rig.amplitude_rad, rig.span_ratio, gliding_at_zero=False))
    ax1.plot(st, full, 'k:', lw=1.5, label=f'full model, theta_m = {exp_deg:g} deg')
    ax1.axhline(1.0, color='k', lw=0.6)
    ax1.set_xlabel(ST_LABEL)
    ax1.set_ylabel('pitch stiffness factor (slope / a0)')
    ax1.set_title('(a) factor vs St (reduced model, eq. 11; 1 = fixed wing)', fontsize=9)
    # fixed f and U: St grows with sin(theta_m), so theta_m -> 0 is the fixed wing (factor 1)
    th = np.radians(np.linspace(0.0, 80, 201))
    scale = np.sin(th) / math.sin(rig.amplitude_rad)

    def at(st_here: float) -> np.ndarray:
        return np.asarray(qsbe.slope_factor_reduced(st_here * scale, th, rig.span_ratio, gliding_at_zero=False))
    ax2.fill_between(np.degrees(th), at(BIO_ST[0]), at(BIO_ST[1]), color='tab:blue', alpha=0.2,
                     label=f'St {BIO_ST[0]:g}-{BIO_ST[1]:g} at {exp_deg:g} deg (biological)')
    for s_ in (0.1, 0.3, 0.5):
        ax2.plot(np.degrees(th), at(s_), lw=1, label=f'St = {s_:g} at {exp_deg:g} deg')
    ax2.axvline(exp_deg, color='k', ls='--', lw=1, label=f'this experiment ({exp_deg:g} deg)')
    ax2.axhline(1.0, color='k', lw=0.6)
    ax2.set_xlabel('wingbeat amplitude theta_m [deg]')
    ax2.set_ylabel('pitch stiffness factor (slope / a0)')
    ax2.set_title('(b) factor vs amplitude at fixed f and U (-> 1 in the fixed-wing limit)', fontsize=9)
    return finish(fig, [ax1, ax2], path)


def effective_aoa_deg(phase: np.ndarray, rhat: np.ndarray, frequency_hz: float, wind_speed_mps: float,
                      rig: Rig, alpha_rad: float = 0.0) -> np.ndarray:
    """alpha_eff [deg] (SI): asin((sin a + k) / |u_eff/U|), k = 2 pi f theta_m R rhat sin(phase) / U."""
    k = 2 * math.pi * frequency_hz * rig.amplitude_rad * rig.tip_radius_m * rhat * np.sin(phase) / wind_speed_mps
    ux, un = 1.0 + k * math.sin(alpha_rad), k * math.cos(alpha_rad)
    return np.degrees(np.arcsin(np.clip((ux * math.sin(alpha_rad) + un * math.cos(alpha_rad)) / np.hypot(ux, un), -1, 1)))


def plot_eff_aoa(path: Path, rig: Rig, frequencies_hz=(2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0),
                 wind_speed_mps: float = 3.0, fastest_wind_mps: float = 6.0) -> Path:
    """Fig. eff_AoA: peak effective angle of attack vs span position for each frequency at the
    slowest wind (alpha = 0), the spanwise mean, and the extreme case."""
    rhat = np.linspace(1 - rig.span_ratio, 1.0, 60)
    r_m = rhat * rig.tip_radius_m
    phase = np.linspace(0, 2 * math.pi, 361)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    cmap = plt.get_cmap('Reds')
    peaks = []
    for i, f in enumerate(frequencies_hz):
        a = effective_aoa_deg(phase[:, None], rhat[None, :], f, wind_speed_mps, rig)
        peak = a.max(axis=0)
        peaks.append(peak.mean())
        ax1.plot(r_m, peak, color=cmap(0.35 + 0.65 * i / max(len(frequencies_hz) - 1, 1)), label=f'{f:g} Hz')
        if f == max(frequencies_hz):
            ax2.plot(np.degrees(phase), a[:, -1], color='tab:purple', lw=1.8,
                     label=f'tip, {f:g} Hz, {wind_speed_mps:g} m/s (most extreme)')
            ax2.plot(np.degrees(phase), a.mean(axis=1), color='tab:red', ls='--', label=f'spanwise mean, {f:g} Hz')
    ax1.set_xlabel('span position r [m] (root to tip)')
    ax1.set_ylabel('peak effective angle of attack [deg]')
    ax1.set_title(f'(a) peak alpha_eff over the wingbeat, U = {wind_speed_mps:g} m/s, alpha = 0', fontsize=9)
    mild = effective_aoa_deg(phase, np.array(1.0), max(frequencies_hz), fastest_wind_mps, rig)
    ax2.plot(np.degrees(phase), mild, color='0.5', label=f'tip, {max(frequencies_hz):g} Hz, {fastest_wind_mps:g} m/s')
    ax2.set_xlabel('wingbeat phase [deg] (0 = top of stroke)')
    ax2.set_ylabel('effective angle of attack [deg]')
    ax2.set_title('(b) alpha_eff over one wingbeat', fontsize=9)
    return finish(fig, [ax1, ax2], path)


def plot_amplitude_study(path: Path, rig: Rig) -> Path:
    """Fig. S4: the full model's factor vs St for several amplitudes (a) and vs the reduced model's
    scaling J0 - 1 + c2 St_sa^2 (b), which collapses the curves at low St."""
    st = np.linspace(1e-3, 0.6, 200)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    cmap = plt.get_cmap('viridis')
    for i, a in enumerate(AMPLITUDES_DEG):
        th = math.radians(a)
        full = np.asarray(qsbe.slope_factor_full(st, th, rig.span_ratio, gliding_at_zero=False))
        c0, c2 = qsbe.reduced_coefficients(th, rig.span_ratio, convention='table')
        colour = cmap(i / (len(AMPLITUDES_DEG) - 1))
        ax1.plot(st, full, color=colour, label=f'theta_m = {a} deg')
        ax2.plot(c0 - 1 + c2 * st ** 2, full, color=colour, label=f'theta_m = {a} deg')
    x = np.linspace(-0.3, 1.7, 10)
    ax2.plot(x, 1 + x, 'k--', lw=0.8, label='reduced model: factor = 1 + x')
    shade_bio_band(ax1)
    ax1.set_xlabel(ST_LABEL)
    ax1.set_ylabel('pitch stiffness factor (full model)')
    ax1.set_title('(a) Strouhal scaling: the amplitudes do not collapse', fontsize=9)
    ax2.set_xlabel('reduced-model scaling x = J0(theta_m) - 1 + c2(theta_m) St^2')
    ax2.set_ylabel('pitch stiffness factor (full model)')
    ax2.set_title('(b) reduced-model scaling: collapse at low St', fontsize=9)
    ax2.set_xlim(-0.3, 1.7)
    ax2.set_ylim(0.6, 2.4)
    return finish(fig, [ax1, ax2], path)


def plot_variants(path: Path, rig: Rig) -> Path:
    """Fig. S5 (model side): the full model and its three variants (factor = slope / a0)."""
    st = np.linspace(0.0, 0.6, 241)
    fig, ax = plt.subplots(figsize=(6.5, 4.6))
    shade_bio_band(ax)
    labels = {'full': 'full', 'no_cos': 'no cos(theta)', 'geometric_aoa': 'geometric alpha',
              'no_wind': 'no effective wind'}
    for v in qsbe.VARIANTS:
        ax.plot(st, qsbe.slope_factor_full(st, rig.amplitude_rad, rig.span_ratio, v), lw=1.5 if v == 'full' else 1,
                label=labels[v])
    ax.set_xlabel(ST_LABEL)
    ax.set_ylabel('pitch stiffness factor (slope / a0)')
    ax.set_title(f'QSBE model variants (theta_m = {math.degrees(rig.amplitude_rad):g} deg; St = 0 is gliding)',
                 fontsize=9)
    return finish(fig, ax, path)


def plot_kinematics(path: Path, rig: Rig) -> Path:
    """Fig. S1: the robot's four-bar kinematics vs the sinusoid the model uses."""
    phase = np.linspace(0, 2 * math.pi, 721)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(np.degrees(phase), np.degrees(theta_fourbar(phase, rig.amplitude_rad)), label='four-bar linkage (robot)')
    ax.plot(np.degrees(phase), np.degrees(theta_sinusoid(phase, rig.amplitude_rad)), '--',
            label='sinusoid theta_m cos(2 pi f t) (model)')
    ax.set_xlabel('wingbeat phase [deg] (0 = top of stroke)')
    ax.set_ylabel('wing angle theta [deg]')
    ax.set_title('Wing kinematics: robot vs the QSBE model', fontsize=9)
    return finish(fig, ax, path)


MODEL_FIGURES = (
    ('stiffness_scaling.png', plot_stiffness_scaling,
     'Fig. stiffness_scaling: flapping factor vs St for several amplitudes (a) and vs amplitude over the biological St band (b)'),
    ('eff_aoa.png', plot_eff_aoa,
     'Fig. eff_AoA: effective angle of attack vs span position and frequency at the slowest wind (3 m/s)'),
    ('amplitude_study.png', plot_amplitude_study,
     'Fig. S4 (amp_model): amplitude study, Strouhal scaling (a) vs the reduced-model scaling (b)'),
    ('model_variants.png', plot_variants, 'Fig. S5 (model_variants), model side: full model and its three variants'),
    ('kinematics.png', plot_kinematics, 'Fig. S1: four-bar vs sinusoidal wing kinematics'),
)


def write_model_figures(out_dir: Path, rig: Rig):
    """Every model figure into ``out_dir``; returns the Figure records."""
    from ._common import Figure
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [Figure(fn(out_dir / name, rig), caption) for name, fn, caption in MODEL_FIGURES]
