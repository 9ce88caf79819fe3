"""A second /motor/heartbeat publisher cannot keep the wings going: the motor follows one lease
holder, refuses the stranger's heartbeats, names both publishers on /diagnostics, and stops
the wings when the holder falls silent (issue 24)."""
import threading
import time

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('flap_msgs.msg')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from flap_common.ros import qos  # noqa: E402
from flap_msgs.msg import WingState  # noqa: E402
from flap_msgs.srv import SetWingbeat  # noqa: E402

TIMEOUT_S = 1.0


class Beats:
    """Heartbeats at 10 Hz from a thread, under a given identity (a copy of a real client's
    message: a Header whose frame_id names the sender)."""

    def __init__(self, probe, frame_id):
        self.pub = probe.node.create_publisher(Header, '/motor/heartbeat', qos.STATE)
        self.frame_id, self.on = frame_id, True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            if self.on:
                msg = Header(frame_id=self.frame_id)
                msg.stamp.sec = int(time.time())
                self.pub.publish(msg)
            time.sleep(0.1)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)


def lease_statuses(diags, node='motor_node'):
    return [(st.level, st.message, {kv.key: kv.value for kv in st.values})
            for d in list(diags) for st in d.status if st.name == f'{node}: lease']


def test_a_strangers_heartbeats_do_not_keep_the_wings_going(tmp_path):
    motor = NodeProcess('flap_motor', 'motor_node', {'watchdog_timeout_s': TIMEOUT_S, 'acceleration_hzps': 10.0},
                        log_dir=tmp_path).start()
    holder_probe, stranger_probe = Probe('sweep_like_client'), Probe('stranger')
    holder = stranger = None
    try:
        states = holder_probe.collect(WingState, '/motor/state', qos.STATE)
        diags = holder_probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        wait_for(lambda: states, 30, '/motor/state')
        holder = Beats(holder_probe, '/sweep_like_client#1')
        wait_for(lambda: holder.pub.get_subscription_count() >= 1, 30, 'motor_node on /motor/heartbeat')
        wait_for(lambda: 'lease taken by /sweep_like_client#1' in motor.log(), 30, 'the holder taking the lease')
        assert holder_probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=3.0)).success
        wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING')
        stranger = Beats(stranger_probe, '/stranger#2')
        wait_for(lambda: lease_statuses(diags) and 'refused' in lease_statuses(diags)[-1][1], 30,
                 'the refused heartbeats on /diagnostics')
        level, message, values = lease_statuses(diags)[-1]
        assert level == b'\x01' and '/stranger#2' in values['refused_from']
        assert '2 publishers on /motor/heartbeat' in message and '/stranger' in message
        assert states[-1].mode == WingState.RUNNING, 'the holder still holds the wings'
        # the holder dies; the stranger keeps beating: the watchdog must still stop the wings
        holder.on = False
        n = len(states)
        wait_for(lambda: any(s.frequency_setpoint_hz == 0.0 for s in states[n:]), 10 * TIMEOUT_S + 20,
                 'the watchdog stopping the wings although the stranger beats on')
        assert 'watchdog: no heartbeat' in motor.log()
        assert motor.alive()
    finally:
        for b in (holder, stranger):
            if b is not None:
                b.close()
        holder_probe.close()
        stranger_probe.close()
        motor.stop(timeout=20)
