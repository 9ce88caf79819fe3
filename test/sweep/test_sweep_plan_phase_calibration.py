"""The plan step phase_calibration: one wind-off flapping trial, wings on, first, tagged."""
import math

import pytest

from flap_analysis.phase_calibration import PHASE_CALIBRATION_PREFIX
from flap_sweep.plan import PlanError, parse_plan
from flap_sweep.trials import expand

GOOD = {'name': 'night', 'body_configs': ['tail', 'half'], 'wings': [False, True],
        'wind_speeds_mps': [4.0], 'frequencies_hz': [0, 2.0], 'angles_deg': [-4, 4]}


def test_the_calibration_trial_runs_first_wind_off_with_the_wings_flapping():
    plan = parse_plan({**GOOD, 'phase_calibration': {'wingbeat_hz': 3.0, 'wingbeats': 60, 'angle_deg': 2}})
    trials = expand(plan)
    assert len(trials) == 1 + 2 * 2 * 2 * 2
    cal = trials[0]
    assert cal.trial_id.startswith(PHASE_CALIBRATION_PREFIX)
    assert cal.wind_speed_mps == 0.0 and cal.frequency_hz == 3.0 and cal.wings_attached
    assert cal.n_wingbeats == 60 and cal.pitch_rad == pytest.approx(math.radians(2))
    assert cal.body_config == 'tail'                      # the plan's first: no extra rig change
    assert not any(t.trial_id.startswith(PHASE_CALIBRATION_PREFIX) for t in trials[1:])


def test_true_takes_the_defaults_and_absent_means_none():
    trials = expand(parse_plan({**GOOD, 'phase_calibration': True}))
    assert trials[0].frequency_hz == 4.0 and trials[0].n_wingbeats == 40 and trials[0].pitch_rad == 0.0
    assert parse_plan(GOOD).phase_calibration is None
    assert not expand(parse_plan(GOOD))[0].trial_id.startswith(PHASE_CALIBRATION_PREFIX)


def test_bad_calibration_steps_are_named():
    with pytest.raises(PlanError) as err:
        parse_plan({**GOOD, 'phase_calibration': {'wingbeat_hz': 0, 'wingbeats': 2, 'body_config': 'full',
                                                  'speed': 1}})
    text = '\n'.join(err.value.problems)
    for key in ('phase_calibration.wingbeat_hz', 'phase_calibration.wingbeats',
                'phase_calibration.body_config', 'phase_calibration.speed'):
        assert key in text, text
    with pytest.raises(PlanError, match='phase_calibration'):
        parse_plan({**GOOD, 'phase_calibration': 'yes'})
    with pytest.raises(PlanError, match='wingbeat_hz'):
        parse_plan({**GOOD, 'phase_calibration': {'wingbeat_hz': 9.0}})   # above the rig's 5 Hz
