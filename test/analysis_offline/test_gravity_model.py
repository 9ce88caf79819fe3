"""Gravity model in place of per-angle wind-off tares (issue 27, tare.when: model).

Independent check: the sim's own physics gives what a per-angle tare leaves (the aerodynamic
load alone) and what a single tare at the reference angle leaves (plus the weight's change
between the angles); subtracting the model fitted on the wind-off still sweep must give the
former back.
"""
import math

import numpy as np
import pytest

from flap_analysis.gravity_model import subtract_gravity_model
from flap_analysis.records import TrialRow
from flap_analysis.reduction import coefficients
from flap_common.rig import Rig
from flap_daq.sim_rig import RigPhysics, RigState

RIG = Rig()
PHYS = RigPhysics(RIG)
ANGLES = np.radians(np.r_[-16:16.1:2.0])
REF = ANGLES[0]


def load(alpha, u, body='tail', wings=False):
    n = 1
    s = RigState(theta=np.zeros(n), theta_dot=np.zeros(n), theta_ddot=np.zeros(n), phase=np.zeros(n),
                 frequency_hz=np.zeros(n), pitch=np.array([alpha]), wind_mps=np.array([u]), rho=np.array([1.2]))
    return PHYS.loads(s, wings, body)[0]


def row(alpha, u, wrench, tid):
    c = coefficients(wrench, alpha, u, 1.2, RIG) if u else None
    f = dict(zip(('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm'), map(float, wrench)))
    return TrialRow(trial_id=tid, sweep_id='s', body_config='tail', wings_attached=False, wind_speed_mps=u,
                    air_density_kgpm3=1.2, frequency_hz=0.0, pitch_rad=float(alpha), strouhal=0.0,
                    n_wingbeats_used=0, cl=float(c['cl'][0]) if c else math.nan,
                    cd=float(c['cd'][0]) if c else math.nan, cm_le=float(c['cm_le'][0]) if c else math.nan,
                    cn=float(c['cn'][0]) if c else math.nan, wind_off=u == 0, nominal_wind_speed_mps=u, **f)


def campaign(extra=lambda a: np.zeros(6), noise=2e-5):
    rng = np.random.default_rng(4)
    tare = load(REF, 0.0) + extra(REF)
    rows, truth = [], {}
    for i, a in enumerate(ANGLES):
        rows.append(row(a, 0.0, load(a, 0.0) + extra(a) - tare + rng.normal(0, noise, 6), f'off{i}'))
        aero = load(a, 4.0) - load(a, 0.0)                         # what a tare at alpha leaves
        rows.append(row(a, 4.0, aero + load(a, 0.0) + extra(a) - tare + rng.normal(0, noise, 6), f'on{i}'))
        truth[f'on{i}'] = aero
    return rows, truth


def test_model_gives_back_what_a_tare_at_every_angle_would():
    rows, truth = campaign()
    before = {r.trial_id: r for r in rows}
    out, notes, problems = subtract_gravity_model(rows, RIG)
    assert not problems, problems
    assert any('leave-one-out' in n for n in notes)
    w = ('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm')
    for r in out:
        if r.trial_id.startswith('on'):
            got = np.array([getattr(r, k) for k in w])
            assert got == pytest.approx(truth[r.trial_id], abs=2e-4)
            cm = coefficients(truth[r.trial_id], r.pitch_rad, 4.0, 1.2, RIG)['cm_le'][0]
            assert r.cm_le == pytest.approx(cm, abs=0.005)
            # without the model the weight's change was in C_M: far more than this tolerance
            assert abs(before[r.trial_id].cm_le - cm) > 0.02 or abs(r.pitch_rad - REF) < 0.1
            assert 'gravity model subtracted' in r.message
        else:
            assert abs(r.ty_nm) < 2e-4       # the still sweep is left as its residuals


def test_a_load_the_model_cannot_explain_is_named():
    # a cable that pulls only once the nose is up: a kink the weight (sin, cos) cannot make
    cable = lambda a: np.array([0, 0, 0, 0, 1e-2 * max(a, 0.0) / 0.28, 0])   # noqa: E731
    rows, _ = campaign(extra=cable)
    _, _, problems = subtract_gravity_model(rows, RIG)
    assert any('off the model' in p for p in problems)


def test_no_still_sweep_is_a_problem_and_rows_stay():
    rows, _ = campaign()
    on = [r for r in rows if not r.wind_off]
    out, _, problems = subtract_gravity_model(on, RIG)
    assert out == on
    assert any('gravity model tail body-only' in p for p in problems)
