"""LiveAnalysis (the node's pure core) fed out of order, as DDS may deliver: same rows as offline."""
import math

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from flap_analysis.bagreader import ContractReader
from flap_bag.contract import CONTRACT_TYPES
from flap_analysis.campaign import Campaign
from flap_analysis.live_analysis import LiveAnalysis
from flap_bag.msgdefs import build_typestore
from flap_analysis.reduction import reduce_trial
from support.synthetic import SetTruth, campaign_trials, write_campaign
from flap_common import topics
from flap_common.rig import Rig
from flap_common.timeutil import stamp_to_ns

RIG = Rig(le_offset_m=0.07, chord_m=0.11, wing_area_m2=0.055)
DEG = math.pi / 180


def same(a, b):
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    sets = {('half', 4.0, 0.0): SetTruth(-1.6, -0.02), ('half', 4.0, 3.0): SetTruth(-2.0, -0.03),
            ('half', 5.0, 3.0): SetTruth(-1.9, -0.03)}
    trials = campaign_trials(sets, np.radians([-10.0, -5.0, 0.0, 5.0, 10.0]), body=SetTruth(0.2, 0.01),
                             n_wingbeats=5, glide_s=1.0, scatter=1e-3)
    path = tmp_path_factory.mktemp('core') / 'bag'
    write_campaign(path, trials, rig=RIG, rate_hz=400.0, noise=0.02, periodic=0.3, seed=9)
    return path, trials


def messages(path):
    """(topic, stamp-ordered stream) lists: raw wrench records, decoded others."""
    streams = {t: [] for t in CONTRACT_TYPES}
    with Reader(path) as reader:
        store, _ = build_typestore(reader.connections)
        for conn, _log, raw in reader.messages():
            if conn.topic == topics.FT_WRENCH:
                streams[conn.topic].append(bytes(raw))
            else:
                streams[conn.topic].append(store.deserialize_cdr(raw, conn.msgtype))
    return streams


def feed(live, topic, m, wall):
    if topic == topics.FT_WRENCH:
        live.add_wrench_raw(m)
    elif topic == topics.MOTOR_WINGBEAT:
        live.add_wingbeat(stamp_to_ns(m.header.stamp), int(m.index))
    elif topic == topics.TUNNEL_STATE:
        live.add_tunnel(stamp_to_ns(m.header.stamp), m.wind_speed_mps, m.air_density_kgpm3, m.wind_speed_source)
    elif topic == topics.SWEEP_EVENTS:
        live.add_event(stamp_to_ns(m.header.stamp), int(m.event), m.sweep_id, m.spec, wall)
    else:
        live.set_rig(Rig.from_msg(m))


def skewed_merge(streams, rng, rig_first=True):
    """Interleave the per-topic streams (each kept in order) with random relative lag."""
    order = []
    if rig_first:
        order += [(topics.RIG_DESCRIPTION, m) for m in streams[topics.RIG_DESCRIPTION]]
    cursors = {t: 0 for t in streams if t != topics.RIG_DESCRIPTION}
    weights = {topics.FT_WRENCH: 40.0, topics.MOTOR_WINGBEAT: 1.0, topics.TUNNEL_STATE: 1.0, topics.SWEEP_EVENTS: 0.3}
    while True:
        live_topics = [t for t, c in cursors.items() if c < len(streams[t])]
        if not live_topics:
            return order
        p = np.array([weights[t] for t in live_topics])
        t = live_topics[rng.choice(len(live_topics), p=p / p.sum())]
        order.append((t, streams[t][cursors[t]]))
        cursors[t] += 1


def offline(path):
    reader = ContractReader([path])
    rows = [reduce_trial(w) for _s, w in reader.windows()]
    camp = Campaign(RIG)
    camp.extend(rows)
    return rows, camp.fit(se_target=0.2 / DEG * DEG)


@pytest.mark.parametrize('seed', [0, 1])
def test_out_of_order_delivery_gives_the_offline_rows_and_slopes(bag, seed):
    path, trials = bag
    rows, fits = offline(path)
    streams = messages(path)
    live = LiveAnalysis(se_target_per_rad=0.2, prebuffer_s=1e4, grace_s=1e4, settle_s=1e9, batch=97)
    got, last_slopes = [], {}
    wall = 0.0
    for i, (topic, m) in enumerate(skewed_merge(streams, np.random.default_rng(seed))):
        feed(live, topic, m, wall)
        if i % 50 == 0:
            wall += 0.01
            up = live.poll(wall)
            got += [r for r, _w in up.trials]
            for s in up.slopes:
                last_slopes[(s.body_config, s.wind_speed_mps, s.frequency_hz)] = s
    up = live.poll(wall)
    got += [r for r, _w in up.trials]
    for s in up.slopes:
        last_slopes[(s.body_config, s.wind_speed_mps, s.frequency_hz)] = s
    assert len(got) == len(rows) == len(trials)
    by_id = {r.trial_id: r for r in got}
    for row in rows:
        assert by_id[row.trial_id] == row, row.trial_id      # dataclass equality: every field
    assert len(last_slopes) == len(fits)
    for f in fits:
        s = last_slopes[(f.body_config, f.wind_speed_mps, f.frequency_hz)]
        for name in ('slope_per_rad', 'slope_se_per_rad', 'intercept', 'qsbe_full_per_rad', 'x_ac_chord',
                     'cm_ac', 'deviation_se', 'se_target_met', 'n_angles', 'a0_per_rad'):
            assert same(getattr(s, name), getattr(f, name)), name
    assert all(f.body_subtracted for f in fits)
    assert live.buffered_samples() < 2 * 400 * 1e4   # bounded by the prebuffer, here large on purpose


def test_waits_for_the_tunnel_stream_before_reducing(bag):
    """A window is not reduced while /tunnel/state lags behind END (its U would miss states)."""
    path, _ = bag
    streams = messages(path)
    live = LiveAnalysis(prebuffer_s=1e4, grace_s=1e4, settle_s=5.0)
    for m in streams[topics.RIG_DESCRIPTION]:
        feed(live, topics.RIG_DESCRIPTION, m, 0.0)
    for topic in (topics.FT_WRENCH, topics.MOTOR_WINGBEAT, topics.SWEEP_EVENTS):
        for m in streams[topic]:
            feed(live, topic, m, 0.0)
    assert live.poll(1.0).trials == []                   # tunnel silent, settle time not over
    for m in streams[topics.TUNNEL_STATE]:
        feed(live, topics.TUNNEL_STATE, m, 1.0)
    rows = [r for r, _ in live.poll(1.5).trials]
    assert len(rows) == len(streams[topics.SWEEP_EVENTS]) // 2
    assert rows == offline(path)[0]


def test_settle_timeout_reduces_without_the_tunnel(bag):
    path, _ = bag
    streams = messages(path)
    live = LiveAnalysis(prebuffer_s=1e4, grace_s=1e4, settle_s=2.0)
    for topic in (topics.RIG_DESCRIPTION, topics.TUNNEL_STATE):
        for m in streams[topic][:3]:          # only the first tunnel states
            feed(live, topic, m, 0.0)
    for topic in (topics.FT_WRENCH, topics.MOTOR_WINGBEAT, topics.SWEEP_EVENTS):
        for m in streams[topic]:
            feed(live, topic, m, 0.0)
    assert live.poll(1.0).trials == []
    rows = [r for r, _ in live.poll(2.5).trials]
    assert rows and all(r.valid for r in rows)
    assert all(r.message == 'tunnel state taken from before START' for r in rows)


def test_bad_inputs():
    with pytest.raises(ValueError, match='se_target'):
        LiveAnalysis(se_target_per_rad=-1.0)
    live = LiveAnalysis()
    live.add_wrench_raw(b'\x00\x01\x00\x00garbage')
    live.flush_wrench()
    assert live.corrupt_records == 1 and 'corrupt' in live.notes[0]
    with pytest.raises(ValueError, match='unknown TrialEvent'):
        live.add_event(0, 7, 's', {'trial_id': 'x'}, 0.0)


def test_waits_for_a_late_rig_description_before_reducing(bag):
    """DDS does not order topics: a latched /rig/description may come after the first END.
    Reducing then would use the default geometry (live != offline); the core waits for it."""
    path, _ = bag
    streams = messages(path)
    live = LiveAnalysis(prebuffer_s=1e4, grace_s=1e4, settle_s=5.0)
    for topic in (topics.FT_WRENCH, topics.MOTOR_WINGBEAT, topics.TUNNEL_STATE, topics.SWEEP_EVENTS):
        for m in streams[topic]:
            feed(live, topic, m, 0.0)
    assert live.poll(1.0).trials == []                   # no rig yet, settle time not over
    for m in streams[topics.RIG_DESCRIPTION]:
        feed(live, topics.RIG_DESCRIPTION, m, 1.0)
    update = live.poll(1.5)
    assert [r for r, _ in update.trials] == offline(path)[0]
    assert update.trials and all(w.rig == RIG for _, w in update.trials)
