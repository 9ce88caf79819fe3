"""Body subtraction rules of Campaign, on hand-made rows."""
import math

import pytest

from flap_analysis.campaign import Campaign
from flap_analysis.records import TrialRow


def row(tid, wings, alpha_deg, cm, u=4.0, f=2.0, cfg='half', valid=True, q_u=None, std=0.01):
    return TrialRow(trial_id=tid, sweep_id='s', body_config=cfg, wings_attached=wings,
                    wind_speed_mps=q_u or u, air_density_kgpm3=1.2, frequency_hz=f,
                    pitch_rad=math.radians(alpha_deg), strouhal=0.1, n_wingbeats_used=8, cl=1.0 + cm,
                    cd=0.1, cm_le=cm, cn=0.5, cl_std=std, cd_std=std, cm_le_std=std, valid=valid,
                    nominal_wind_speed_mps=u, start_ns=hash(tid) % 1000)


def test_subtracts_coefficients_and_combines_stds():
    c = Campaign()
    c.extend([row('w0', True, 0, -0.10), row('b0', False, 0, 0.03, q_u=4.03, std=0.02),
              row('w5', True, 5, -0.20), row('b5', False, 5, 0.05)])
    rows = {r.trial_id: r for r in c.wings_rows()}
    assert rows['w0'].body_subtracted and rows['w0'].cm_le == pytest.approx(-0.13)
    assert rows['w0'].cl == pytest.approx((1 - 0.10) - (1 + 0.03))
    assert rows['w0'].cm_le_std == pytest.approx(math.hypot(0.01, 0.02))
    assert rows['w5'].cm_le == pytest.approx(-0.25) and 'b5' in rows['w5'].message
    assert c.notes == []


def test_replicates_match_on_nominal_values_within_tolerance():
    c = Campaign()
    c.extend([row('w', True, 3, -0.1), row('other_cfg', False, 3, 9.0, cfg='tail'),
              row('other_f', False, 3, 9.0, f=2.5), row('other_a', False, 4, 9.0),
              row('other_u', False, 3, 9.0, u=4.5), row('close', False, 3.01, 0.02, u=4.02),
              row('bad', False, 3, 9.0, valid=False)])
    (w,) = c.wings_rows()
    assert w.cm_le == pytest.approx(-0.12)
    assert c.replicates(c.rows[0]) == [c.rows[5]]


def test_several_replicates_are_averaged():
    c = Campaign()
    c.extend([row('w', True, 0, 0.0), row('b1', False, 0, 0.02), row('b2', False, 0, 0.04)])
    (w,) = c.wings_rows()
    assert w.cm_le == pytest.approx(-0.03)


def test_partial_sets_leave_out_the_unmatched_trials_and_say_so():
    c = Campaign()
    c.extend([row('w0', True, 0, -0.1), row('b0', False, 0, 0.03), row('w5', True, 5, -0.2)])
    rows = c.wings_rows()
    assert [r.trial_id for r in rows] == ['w0'] and rows[0].body_subtracted
    assert any('w5' in n and 'left out' in n for n in c.notes)
    every = {r.trial_id: r for r in c.all_rows()}
    assert not every['w5'].body_subtracted and every['w5'].cm_le == -0.2


def test_a_set_without_any_replicate_stays_raw():
    c = Campaign()
    c.extend([row('w0', True, 0, -0.1), row('w5', True, 5, -0.2)])
    rows = c.wings_rows()
    assert len(rows) == 2 and not any(r.body_subtracted for r in rows) and c.notes == []
