"""Phase calibration core: a known offset in synthetic wind-off loads is recovered, with its SE."""
import math

import numpy as np
import pytest

from flap_analysis.phase_calibration import (PhaseFit, calibrate, fit_offset, lost_step_notes,
                                             wingbeat_harmonics)
from flap_analysis.assembler import TrialWindow
from flap_analysis.trialspec import TrialSpec
from flap_common.rig import Rig

FS = 2000.0
F = 5.0
AMP = math.pi / 6
M_RC = 0.010 * 0.143         # wing mass x centre-of-mass radius
K_DRAG = 0.0012              # still-air drag: fz = -K theta_dot |theta_dot| cos(theta)


def synthetic_fz(t: np.ndarray, offset_deg: float, seed: int = 0, noise: float = 0.01) -> np.ndarray:
    """Body-z load of two rigid wings, theta = theta_m cos(phi_true), written out by hand."""
    w = 2 * np.pi * F
    phi = w * t - math.radians(offset_deg)           # phi_true = phi_reported - offset
    th = AMP * np.cos(phi)
    thd = -AMP * w * np.sin(phi)
    thdd = -AMP * w * w * np.cos(phi)
    inertia = -2 * M_RC * (thdd * np.cos(th) - thd ** 2 * np.sin(th))
    drag = -K_DRAG * thd * np.abs(thd) * np.cos(th)
    gear = 0.05 * np.sin(2 * w * t + 1.0) + 0.02 * np.sin(4 * w * t + 0.3)   # even: not the wings'
    rng = np.random.default_rng(seed)
    return -0.3 + inertia + drag + gear + rng.normal(0, noise, t.size)


def fourbar_fz(t: np.ndarray, offset_deg: float, seed: int = 0, noise: float = 0.01) -> np.ndarray:
    """The same loads for the lab's crank-rocker theta(phi), differentiated numerically in time."""
    from flap_common.kinematics import theta_fourbar
    w, h = 2 * np.pi * F, 1e-5

    def theta(tt):
        return theta_fourbar(w * tt - math.radians(offset_deg), AMP)
    th = theta(t)
    thd = (theta(t + h) - theta(t - h)) / (2 * h)
    s_dd = (np.sin(theta(t + h)) - 2 * np.sin(th) + np.sin(theta(t - h))) / (h * h)
    rng = np.random.default_rng(seed)
    return -2 * M_RC * s_dd - K_DRAG * thd * np.abs(thd) * np.cos(th) + rng.normal(0, noise, t.size)


def trial(offset_deg: float, n_beats: int = 40, seed: int = 0, model=synthetic_fz):
    t = np.arange(int(n_beats / F * FS)) / FS
    t_ns = np.round(t * 1e9).astype(np.int64)
    wb = np.round(np.arange(n_beats + 1) / F * 1e9).astype(np.int64)
    return t_ns, model(t, offset_deg, seed), wb


@pytest.mark.parametrize('offset', [0.0, 37.0, -150.0, 95.0])
@pytest.mark.parametrize('kinematics', ['sinusoid', 'fourbar'])
def test_a_known_offset_is_recovered_with_an_honest_se(offset, kinematics):
    model = synthetic_fz if kinematics == 'sinusoid' else fourbar_fz
    t_ns, fz, wb = trial(offset, model=model)
    fit = fit_offset(wingbeat_harmonics(t_ns, fz, wb), AMP, kinematics)
    assert fit.n_wingbeats == 40
    assert fit.offset_deg == pytest.approx(offset, abs=0.2)
    assert 0 < fit.se_deg < 0.2
    assert abs(fit.offset_deg - offset) < 4 * fit.se_deg + 0.01
    assert fit.inertia_amp_n == pytest.approx(2 * M_RC * (2 * np.pi * F) ** 2, rel=0.02)
    assert fit.drag_amp_n > 0


def test_the_first_harmonic_alone_would_be_fooled_by_the_drag():
    """Why the fit models the drag: the first harmonic's phase is off by tens of degrees."""
    t_ns, fz, wb = trial(0.0)
    c1 = wingbeat_harmonics(t_ns, fz, wb)[:, 0].mean()
    assert abs(math.degrees(np.angle(c1))) > 10
    assert fit_offset(wingbeat_harmonics(t_ns, fz, wb), AMP, 'sinusoid').offset_deg == pytest.approx(0, abs=0.2)


def test_the_top_counts_line_removes_the_offset():
    """Re-deriving the phase from the counts with the new top_counts gives the true phase."""
    cpw, old_top, offset = 51200.0, 1000.0, 37.0
    fit = PhaseFit(offset, 0.1, 1.0, 0.1, 40, 1.0, ('t',))
    top = fit.top_counts(cpw, old_top)
    assert top == pytest.approx(old_top + offset / 360 * cpw)
    counts = np.linspace(0, 3 * cpw, 50)
    phi_reported = 2 * np.pi * (counts - old_top) / cpw     # the Galil backend's phase
    phi_true = phi_reported - math.radians(offset)
    phi_new = 2 * np.pi * (counts - top) / cpw
    assert np.allclose(np.angle(np.exp(1j * (phi_new - phi_true))), 0, atol=1e-9)
    assert f'galil.top_counts: {round(top)}' in fit.report(cpw, old_top)
    assert 'phase offset: 37.00 +- 0.10 deg' in fit.report(cpw, old_top)
    assert PhaseFit(-10.0, 0.1, 1, 0, 4, 1).top_counts(cpw) == pytest.approx(cpw * 350 / 360)


def test_too_few_wingbeats_or_no_flapping_is_a_clear_error():
    t_ns, fz, wb = trial(0.0, n_beats=3)
    with pytest.raises(ValueError, match='at least 4 complete wingbeats'):
        fit_offset(wingbeat_harmonics(t_ns, fz, wb), AMP, 'sinusoid')


def _window(tid: str, offset: float, seed: int, model=synthetic_fz) -> TrialWindow:
    t_ns, fz, wb = trial(offset, n_beats=20, seed=seed, model=model)
    w = np.zeros((t_ns.size, 6))
    w[:, 2] = fz
    spec = TrialSpec(tid, 'half', True, 0.0, F, 0.0, 20, 0.0)
    return TrialWindow(spec, 's', int(t_ns[0]), int(t_ns[-1]), t_ns, w, wb, np.arange(wb.size), 0.0,
                       1.2, 1, 'window', Rig())


def test_lost_steps_between_trials_are_flagged_naming_the_trials():
    wins = [_window('a', 12.0, 1), _window('b', 12.0, 2), _window('c', 19.0, 3)]
    pooled, per, notes = calibrate(wins, kinematics='sinusoid')
    assert [round(p.offset_deg) for p in per] == [12, 12, 19]
    assert len(notes) == 1 and "'b'" in notes[0] and "'c'" in notes[0] and 'LOST STEPS' in notes[0]
    assert 'no encoder' in notes[0]
    _, _, quiet = calibrate(wins[:2], kinematics='sinusoid')
    assert quiet == []
    assert lost_step_notes([]) == []


def test_only_wind_off_flapping_trials_with_wings_count():
    win = _window('windon', 0.0, 1)
    on = TrialWindow(TrialSpec('windon', 'half', True, 3.0, F, 0.0, 20, 0.0), *[getattr(win, k) for k in (
        'sweep_id', 'start_ns', 'end_ns', 't_ns', 'wrench', 'wingbeat_ns', 'wingbeat_index',
        'wind_speed_mps', 'air_density_kgpm3', 'n_tunnel_states', 'tunnel_source')])
    pooled, per, notes = calibrate([on], kinematics='sinusoid')
    assert pooled is None and per == []


def test_the_plans_calibration_trial_is_the_reference_and_the_others_are_checked_against_it():
    wins = [_window('phasecal-half-wings-U0.00-f5.00-a+000.000', 12.0, 1), _window('later', 19.0, 2)]
    pooled, per, notes = calibrate(wins, kinematics='sinusoid')
    assert pooled.trial_ids == ('phasecal-half-wings-U0.00-f5.00-a+000.000',)
    assert pooled.offset_deg == pytest.approx(12.0, abs=0.3)
    assert len(notes) == 1 and "'later'" in notes[0]


def test_flap_analyze_rows_carry_the_offset_and_lost_steps_are_a_problem():
    from flap_analysis.phase_calibration import row_lost_step_notes
    from flap_analysis.reduction import reduce_trial
    wins = [_window('a', 30.0, 1, fourbar_fz), _window('b', 30.0, 2, fourbar_fz),
            _window('c', 41.0, 3, fourbar_fz)]
    for i, w in enumerate(wins):
        w.start_ns += i * 10**12
    rows = [reduce_trial(w, Rig()) for w in wins]
    assert all(r.valid for r in rows), [r.message for r in rows]
    # the rows use the lab's fourbar model
    assert [r.phase_offset_deg for r in rows] == pytest.approx([30.0, 30.0, 41.0], abs=0.3)
    assert all(0 < r.phase_offset_se_deg < 0.3 for r in rows)
    notes = row_lost_step_notes(rows)
    assert len(notes) == 1 and "'b'" in notes[0] and "'c'" in notes[0]
    assert row_lost_step_notes(rows[:2]) == []
