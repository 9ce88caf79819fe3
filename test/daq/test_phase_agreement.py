"""motor_node (sim) + daq_node (sim) over DDS: the DAQ's wing phase agrees with /motor/wingbeat.

From the wingbeat stamps alone (top of stroke, theta = +theta_m) we rebuild each sample's phase,
predict the rig's load with the sim physics at that phase, and fit the time shift between the
prediction and the published samples: it must be below one sample, and the residual must be the
sensor noise (a phase error of a few samples would leave ~10x more).
"""
import math

import numpy as np

from rosproc import NodeProcess, Probe, wait_for

from flap_common.rig import Rig
from flap_common.ros import qos
from flap_daq.sim_rig import RigPhysics, RigState

FS = 9000.0
F = 3.0


def ns(st) -> int:
    return st.sec * 10**9 + st.nanosec


def test_daq_phase_agrees_with_motor_wingbeats():
    from flap_msgs.msg import WingState, Wingbeat, WrenchBlock
    from flap_msgs.srv import SetWingbeat
    from std_srvs.srv import Trigger
    motor = NodeProcess('flap_motor', 'motor_node', {
        'kinematics': 'sinusoid', 'acceleration_hzps': 10.0, 'watchdog_timeout_s': 0.0})
    daq = NodeProcess('flap_daq', 'daq_node', {'publish_samples': False})
    with motor, daq, Probe('phase_probe') as probe:
        blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
        beats = probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS)
        states = probe.collect(WingState, '/motor/state', qos.STATE)
        wait_for(lambda: len(blocks) >= 3, 30, 'daq blocks')
        resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=F), 30)
        assert resp.success, resp.message
        # past the ramp: a state RUNNING at the setpoint, then the first wingbeat stamped after it
        wait_for(lambda: states and states[-1].mode == WingState.RUNNING and states[-1].at_setpoint, 60,
                 'the wings at 3 Hz')
        steady_ns = ns(states[-1].header.stamp)
        wait_for(lambda: any(ns(b.header.stamp) > steady_ns for b in list(beats)), 30, 'a steady wingbeat')
        k0 = next(i for i, b in enumerate(list(beats)) if ns(b.header.stamp) > steady_ns)
        wait_for(lambda: len(beats) >= k0 + 10, 30, 'ten wingbeats')
        # the samples of those wingbeats: blocks reaching past the tenth wingbeat's stamp
        last_beat = ns(beats[k0 + 9].header.stamp)
        wait_for(lambda: ns(blocks[-1].header.stamp) > last_beat, 30, 'blocks past the last wingbeat')
        got_blocks, got_beats = list(blocks), beats[k0:k0 + 10]     # samples chosen by the beats below
        probe.call(Trigger, '/motor/stop', Trigger.Request(), 30)
        assert motor.alive(), motor.log()
        assert daq.alive(), daq.log()

    t = np.concatenate([ns(b.header.stamp) + np.round(np.arange(len(b.fz)) * 1e9 / FS)
                        for b in got_blocks]).astype(np.int64)
    fz = np.concatenate([np.asarray(b.fz) for b in got_blocks])
    tb = np.array([ns(b.header.stamp) for b in got_beats], dtype=np.int64)
    assert np.allclose(np.diff(tb), 1e9 / F, rtol=1e-6)               # steady 3 Hz
    # phase of every sample inside complete wingbeats, from the motor's stamps only
    inside = (t >= tb[0]) & (t < tb[-1])
    t, fz = t[inside], fz[inside]
    i = np.searchsorted(tb, t, side='right') - 1
    phase = 2 * np.pi * (t - tb[i]) / (tb[i + 1] - tb[i])
    rig = Rig()

    def predicted(ph):
        w = 2 * np.pi * F
        n = ph.shape[0]
        s = RigState(rig.amplitude_rad * np.cos(ph), -rig.amplitude_rad * w * np.sin(ph),
                     -rig.amplitude_rad * w * w * np.cos(ph), ph, np.full(n, F), np.zeros(n),
                     np.zeros(n), np.full(n, 1.204))
        return RigPhysics(rig).loads(s, wings_attached=True, body_config='half')[:, 2]

    model = predicted(phase)
    slope = (predicted(phase + 1e-4) - predicted(phase - 1e-4)) / 2e-4
    # fz ~ c + model(phase + d): least squares for the offset c and the phase shift d
    A = np.column_stack([np.ones_like(model), slope])
    (c, d), *_ = np.linalg.lstsq(A, fz - model, rcond=None)
    one_sample = 2 * np.pi * F / FS
    assert abs(d) < one_sample, f'phase shift {d / one_sample:.2f} samples'
    resid = fz - model - c - d * slope
    assert resid.std() < 2.0 * 0.012, resid.std()                    # sensor noise ~0.012 N
    assert np.ptp(model) > 1.0                                        # the test has teeth
    assert math.isfinite(c)
