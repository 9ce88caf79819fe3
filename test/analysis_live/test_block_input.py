"""analysis_node with input:=block reduces a trial fed as /ft/wrench_block (DESIGN.md coefficients)."""
import math
import time

from rosproc import NodeProcess, Probe, wait_for

from flap_common import topics
from flap_common.ros import qos

NS = 1_000_000_000


def test_gliding_trial_from_wrench_blocks():
    from flap_msgs.msg import RigDescription, TrialEvent, TrialResult, TunnelState, WrenchBlock
    rate, u, rho, alpha = 1000.0, 5.0, 1.1, math.radians(6.0)
    fx, fz, ty = -0.2, 1.5, 0.03
    with Probe('block_feed') as probe, NodeProcess('flap_analysis', 'analysis_node', {'input': 'block'}) as node:
        results = probe.collect(TrialResult, topics.ANALYSIS_TRIAL_RESULT)
        n = probe.node
        p_rig = n.create_publisher(RigDescription, topics.RIG_DESCRIPTION, qos.LATCHED)
        p_blk = n.create_publisher(WrenchBlock, topics.FT_BLOCK, qos.SENSOR)
        p_tun = n.create_publisher(TunnelState, topics.TUNNEL_STATE, qos.EVENTS)
        p_ev = n.create_publisher(TrialEvent, topics.SWEEP_EVENTS, qos.EVENTS)
        wait_for(lambda: all(p.get_subscription_count() for p in (p_rig, p_blk, p_tun, p_ev)), 30,
                 f'analysis_node subscriptions\n{node.log()}')
        p_rig.publish(RigDescription(chord_m=0.1, span_m=0.25, tip_radius_m=0.313, amplitude_rad=math.pi / 6,
                                     wing_area_m2=0.05, le_offset_m=0.063, sensor_serial='T'))
        time.sleep(1.0)
        t0 = 10 * NS

        def stamp(msg, t):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t), NS)
            return msg

        def event(kind, t):
            e = stamp(TrialEvent(event=kind, sweep_id='blk'), t)
            e.spec.trial_id, e.spec.body_config, e.spec.wings_attached = 'glide-1', 'half', True
            e.spec.wind_speed_mps, e.spec.pitch_rad, e.spec.duration_s = u, alpha, 1.0
            p_ev.publish(e)
        for k in range(30):                      # 3 s of 100-sample blocks, trial window [1 s, 2 s]
            tb = t0 + k * NS // 10
            if k == 10:
                event(0, tb)
            if k == 20:
                event(1, tb)
            p_tun.publish(stamp(TunnelState(wind_speed_mps=u, air_density_kgpm3=rho), tb))
            blk = stamp(WrenchBlock(sample_rate_hz=rate, first_index=100 * k), tb)
            blk.fx, blk.fy, blk.fz = [fx] * 100, [0.0] * 100, [fz] * 100
            blk.tx, blk.ty, blk.tz = [0.0] * 100, [ty] * 100, [0.0] * 100
            p_blk.publish(blk)
            time.sleep(0.01)
        wait_for(lambda: len(results) >= 1, 30, f'a TrialResult\n{node.log()}')
    r = results[0]
    assert r.valid, r.message
    qs = 0.5 * rho * u * u * 0.05
    lift = fx * math.sin(alpha) + fz * math.cos(alpha)
    drag = fz * math.sin(alpha) - fx * math.cos(alpha)
    m_le = -ty - 0.063 * fz
    assert math.isclose(r.cl, lift / qs, rel_tol=1e-12)
    assert math.isclose(r.cd, drag / qs, rel_tol=1e-12)
    assert math.isclose(r.cm_le, m_le / (qs * 0.1), rel_tol=1e-12)
    assert r.n_wingbeats_used == 0 and r.strouhal == 0.0
