"""Run-time parameter changes may narrow the safety limits, never widen them past their
start-up values (issue 24: any host could widen the pitch limits to +-45 deg)."""
from flap_motor.narrowing import MOTOR_LIMITS, TUNNEL_LIMITS, widening

START = {'max_frequency_hz': 5.0, 'acceleration_hzps': 2.0, 'estop_deceleration_hzps': 10.0,
         'pitch_min_deg': -16.0, 'pitch_max_deg': 16.0, 'pitch_margin_deg': 1.0}


def test_narrowing_is_allowed_and_back_to_the_start_up_value_too():
    assert widening(START, {'pitch_max_deg': 5.0, 'pitch_min_deg': -5.0, 'max_frequency_hz': 2.0,
                            'estop_deceleration_hzps': 20.0}, MOTOR_LIMITS) is None
    assert widening(START, {'pitch_max_deg': 16.0}, MOTOR_LIMITS) is None


def test_widening_past_the_start_up_value_is_refused_with_a_reason():
    for name, value in (('pitch_max_deg', 45.0), ('pitch_min_deg', -45.0), ('max_frequency_hz', 5.1),
                        ('estop_deceleration_hzps', 1.0), ('pitch_margin_deg', 3.0), ('acceleration_hzps', 20.0)):
        why = widening(START, {name: value}, MOTOR_LIMITS)
        assert why and name in why and 'start-up value' in why and 'restart' in why, (name, why)
    assert 'not a number' in widening(START, {'pitch_max_deg': 'x'}, MOTOR_LIMITS)
    assert widening(START, {'pitch_max_deg': float('nan')}, MOTOR_LIMITS)
    assert widening({'max_wind_speed_mps': 3.0}, {'max_wind_speed_mps': 5.0}, TUNNEL_LIMITS)
    assert widening({'max_wind_speed_mps': 3.0}, {'other': 5.0}, TUNNEL_LIMITS) is None
