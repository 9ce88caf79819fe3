"""FrequencyStatus (flap_common.frequency_status) against diagnostic_updater's rules, with
rates chosen so the expected level follows by hand: [min (1 - tol), max (1 + tol)] over a window."""
import pytest

from flap_common.frequency_status import ERROR, OK, WARN, FrequencyBounds, FrequencyStatus


def run(rate_hz, periods=6, bounds=FrequencyBounds(9000.0, 9000.0)):
    st, t, total = FrequencyStatus(bounds, 0.0), 0.0, 0
    for _ in range(periods):
        t += 1.0
        total += int(rate_hz)
        st.set_total(total)
        out = st.status(t)
    return out


def test_levels_and_keys():
    level, message, values = run(9000)
    assert level == OK and message == 'Desired frequency met'
    assert values['Actual frequency (Hz)'] == '9000.000000'
    assert values['Minimum acceptable frequency (Hz)'] == '8100.000000'
    assert values['Maximum acceptable frequency (Hz)'] == '9900.000000'
    assert values['Duration of window (s)'] == '5.000000', 'window_size periods'
    assert run(8000)[:2] == (WARN, 'Frequency too low.')
    assert run(10000)[:2] == (WARN, 'Frequency too high.')
    assert run(0)[:2] == (ERROR, 'No events recorded.')


def test_the_window_forgets_old_periods():
    st = FrequencyStatus(FrequencyBounds(100.0, 100.0, window_size=2), 0.0)
    st.set_total(100)
    st.status(1.0)
    st.set_total(200)
    st.status(2.0)
    st.set_total(200)       # stalled for three periods
    st.status(3.0)
    st.status(4.0)
    level, message, values = st.status(5.0)
    assert level == ERROR and values['Events in window'] == '0'


def test_bad_bounds_are_named():
    with pytest.raises(ValueError, match='min_hz'):
        FrequencyBounds(10.0, 5.0)
