"""analysis_node (a real process) publishes its health on /diagnostics: trials ended, analysed,
invalid (with the reason), late, and the lag behind the newest END, at the levels its diag_*
parameters set. The events are stamped by the test, so every number is known in advance."""
import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from flap_msgs.msg import TrialEvent  # noqa: E402

from flap_common.ros import qos  # noqa: E402

NAME = 'analysis_node: live analysis'


def statuses(diags):
    return [(st.level, st.message, {kv.key: kv.value for kv in st.values})
            for d in list(diags) for st in d.status if st.name == NAME]


def event(kind, trial_id, t_s):
    msg = TrialEvent(event=kind, sweep_id='diag')
    msg.spec.trial_id, msg.spec.body_config, msg.spec.wings_attached = trial_id, 'half', True
    msg.spec.wind_speed_mps, msg.spec.frequency_hz, msg.spec.n_wingbeats = 4.0, 2.0, 4
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t_s), int(round((t_s % 1) * 1e9))
    return msg


def test_diagnostics_count_lag_invalid_and_late_trials():
    # grace_s long: the windows of a and b (no samples arrive) stay open, so they lag;
    # the END of c has no START: the assembler reports it invalid at once, late (b ended after it)
    params = {'grace_s': 3600.0, 'settle_s': 0.0, 'diag_period_s': 0.2, 'diag_lag_warn_trials': 3,
              'diag_lag_error_trials': 0, 'diag_lag_warn_s': 60.0, 'diag_lag_error_s': 0.0,
              'diag_invalid_warn': 1, 'diag_invalid_error': 1, 'diag_late_warn': 0}
    with Probe('analysis_diag_probe', events_executor=False) as probe, \
            NodeProcess('flap_analysis', 'analysis_node', params) as node:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.EVENTS)
        wait_for(lambda: statuses(diags), 60, f'/diagnostics from analysis_node\n{node.log()}')
        level, message, values = statuses(diags)[-1]
        assert level == DiagnosticStatus.OK and message == 'waiting for trials', message
        assert {'trials_ended', 'trials_analysed', 'trials_invalid', 'last_invalid_reason', 'trials_late',
                'lag_trials', 'lag_s'} <= set(values)

        pub = probe.node.create_publisher(TrialEvent, '/sweep/events', qos.EVENTS)
        wait_for(lambda: pub.get_subscription_count() >= 1, 30, 'analysis_node on /sweep/events')
        pub.publish(event(TrialEvent.START, 'a', 100.0))
        pub.publish(event(TrialEvent.END, 'a', 102.0))
        wait_for(lambda: statuses(diags)[-1][2]['lag_trials'] == '1', 30, 'trial a pending')
        level, message, values = statuses(diags)[-1]
        assert level == DiagnosticStatus.OK and values['lag_s'] == '0.000', message
        pub.publish(event(TrialEvent.START, 'b', 170.0))
        pub.publish(event(TrialEvent.END, 'b', 172.0))
        # 2 trials behind (below 3), but 172 - 102 = 70 s of stamp >= 60: WARN
        wait_for(lambda: statuses(diags)[-1][2]['lag_trials'] == '2', 30, 'trial b pending')
        level, message, values = statuses(diags)[-1]
        assert level == DiagnosticStatus.WARN and 'analysis lags: 2 trial(s), 70.0 s' in message, message
        assert values['lag_s'] == '70.000' and values['trials_ended'] == '2'

        pub.publish(event(TrialEvent.END, 'c', 150.0))
        wait_for(lambda: statuses(diags)[-1][2]['trials_analysed'] == '1', 30, 'trial c reduced (invalid)')
        level, message, values = statuses(diags)[-1]
        assert level == DiagnosticStatus.ERROR, message               # diag_invalid_error = 1
        assert 'END without a matching START' in values['last_invalid_reason']
        assert (values['trials_ended'], values['trials_invalid'], values['trials_late']) == ('3', '1', '1')
        assert (values['lag_trials'], values['lag_s'], values['sweep_id']) == ('2', '70.000', 'diag')


def test_a_warn_threshold_above_its_error_threshold_is_refused_at_start():
    node = NodeProcess('flap_analysis', 'analysis_node',
                       {'diag_lag_warn_trials': 20, 'diag_lag_error_trials': 5}).start()
    code = node.wait(timeout=60)
    node.stop()
    assert code == 2, node.log()
    assert 'WARN threshold (20) is above the ERROR threshold (5)' in node.log()
