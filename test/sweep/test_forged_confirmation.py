"""A forged /recorder/trials confirmation is ignored and reported: a stranger that echoes the
sweep's END events onto /recorder/trials must not get an unrecorded trial journaled verified
(issue 24). Here no recorder runs at all, recorder_confirm is required: the only confirmations
are the forger's, so no trial may complete. The forger also claims on /recorder/disk to be
writing, a second behind: that must not stretch the sweep's wait either."""

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('rclpy')
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue  # noqa: E402

from flap_common.ros import qos  # noqa: E402
from flap_msgs.msg import TrialEvent  # noqa: E402
from flap_sweep.disk_space import DiskReport  # noqa: E402
from flap_sweep.journal import completed_ids, journal_path, read_journal  # noqa: E402
from test_sweep_node import Goal, plan_yaml, rig  # noqa: E402,F401  (rig: the module fixture)

CONFIRM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_a_forged_confirmation_is_ignored_and_reported(rig, tmp_path):  # noqa: F811 (the fixture)
    probe, _, _ = rig
    forger = Probe('forger', events_executor=False)
    pub = forger.node.create_publisher(TrialEvent, '/recorder/trials', CONFIRM_QOS)
    echoed = []

    def echo(msg):
        if msg.event == TrialEvent.END:
            pub.publish(msg)
            echoed.append(msg.spec.trial_id)
    forger.node.create_subscription(TrialEvent, '/sweep/events', echo, qos.EVENTS)
    disk = forger.node.create_publisher(DiagnosticStatus, '/recorder/disk', CONFIRM_QOS)

    def progress():                      # "written up to a second ago", advancing, plenty of disk
        now = forger.node.get_clock().now().nanoseconds
        report = DiskReport(0, 'ok', '/bag', '/', 10**12, 10**12, 1e3, True, written_through_ns=now - 10**9)
        disk.publish(DiagnosticStatus(level=DiagnosticStatus.OK, name='recorder: disk', message='ok',
                                      values=[KeyValue(key=k, value=v) for k, v in report.to_values().items()]))
    forger.node.create_timer(0.5, progress)
    sweep = NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path), 'startup_timeout_s': 30.0,
                                                     'recorder_confirm': 'required', 'recorder_timeout_s': 3.0},
                        log_dir=tmp_path).start()
    goal = None
    try:
        goal = Goal(probe, plan_yaml('forged', wings='[true]', freqs='[0]', n=4, post_trial='false'))
        wait_for(lambda: echoed, 120, 'the forger echoing an END')
        wait_for(lambda: 'a confirmation from /forger was ignored' in sweep.log() or not sweep.alive(), 30,
                 'the sweep ignoring the forged confirmation')
        wait_for(lambda: 'the recorder did not confirm' in sweep.log(), 60, 'the trial not confirmed')
        assert 'not only /recorder_node: its write progress is not used' in sweep.log()
        assert 'is catching up' not in sweep.log() and 'behind END' not in sweep.log()
        records, _ = read_journal(journal_path(tmp_path, 'forged'))
        assert not completed_ids(records), 'a trial no bag holds was journaled verified'
        goal.cancel()
        goal.result(120)
    finally:
        if goal is not None:
            goal.close()
        forger.close()
        sweep.stop(timeout=30)
