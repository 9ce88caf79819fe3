"""Foxglove view core: block CDR reader, block-mean decimator, ros2msg schemas, the layout."""
import json
import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from flap_analysis.foxglove.block_cdr import BlockCdrError, decode_block
from flap_analysis.foxglove.channels import PREVIEW, served_channels
from flap_analysis.foxglove.decimator import BlockMeanDecimator
from flap_analysis.foxglove.schemas import Ros2MsgSchemas, SchemaError

ROOT = Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / 'src' / 'flap_msgs' / 'msg'
LAYOUT = ROOT / 'src' / 'flap_analysis' / 'foxglove' / 'flap_rig.json'


def rosbags_store():
    """An independent typestore: Jazzy + our .msg files parsed by rosbags directly."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for p in MSG_DIR.glob('*.msg'):
        types.update(get_types_from_msg(p.read_text(), f'flap_msgs/msg/{p.stem}'))
    store.register(types)
    return store


def block_bytes(store, stamp_ns, first, w, rate=9000.0, frame='ft_sensor', little=True, device_rate=None):
    WB = store.types['flap_msgs/msg/WrenchBlock']
    H = store.types['std_msgs/msg/Header']
    T = store.types['builtin_interfaces/msg/Time']
    msg = WB(header=H(stamp=T(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame),
             sample_rate_hz=rate, first_index=first, device_rate_hz=rate if device_rate is None else device_rate,
             **{k: np.ascontiguousarray(w[:, i]) for i, k in enumerate(('fx', 'fy', 'fz', 'tx', 'ty', 'tz'))})
    return bytes(store.serialize_cdr(msg, 'flap_msgs/msg/WrenchBlock', little_endian=little))


def test_block_reader_matches_rosbags_serialization():
    store = rosbags_store()
    rng = np.random.default_rng(1)
    for n, frame, little in ((900, 'ft_sensor', True), (1, 'x', True), (7, 'abcdefg', False)):
        w = rng.normal(size=(n, 6))
        data = block_bytes(store, 1_700_000_000_123_456_789, 12345, w, frame=frame, little=little)
        b = decode_block(data)
        assert b.stamp_ns == 1_700_000_000_123_456_789 and b.first_index == 12345
        assert b.sample_rate_hz == 9000.0 and b.frame_id == frame and b.device_rate_hz == 9000.0
        np.testing.assert_array_equal(b.wrench, w)
    drifting = decode_block(block_bytes(store, 5, 0, np.ones((3, 6)), rate=9045.0, device_rate=9000.0))
    assert (drifting.sample_rate_hz, drifting.device_rate_hz) == (9045.0, 9000.0)
    empty = decode_block(block_bytes(store, 5, 0, np.zeros((0, 6))))
    assert empty.wrench.shape == (0, 6)


def test_block_reader_refuses_garbage_and_truncation():
    store = rosbags_store()
    data = block_bytes(store, 5, 0, np.ones((10, 6)))
    with pytest.raises(BlockCdrError, match='past the end|truncated'):
        decode_block(data[:-9])
    with pytest.raises(BlockCdrError, match='not a CDR record'):
        decode_block(b'\x07\x07' + data[2:])


def blocks_of(w, per_block, rate=9000.0, t0=10**18, first=0):
    for s in range(0, len(w), per_block):
        yield t0 + round(s * 1e9 / rate), rate, first + s, w[s:s + per_block]


@pytest.mark.parametrize('per_block', [900, 7, 1000])
def test_decimator_is_the_mean_of_each_18_sample_bin(per_block):
    rng = np.random.default_rng(2)
    w = rng.normal(size=(9000 * 2, 6))
    dec = BlockMeanDecimator(500.0)
    ts, ws = zip(*(dec.add(*b) for b in blocks_of(w, per_block)))
    t, m = np.concatenate(ts), np.concatenate(ws)
    # samples 0..17 -> point 0, 18..35 -> point 1, ...; the last bin is still open
    expect = w.reshape(-1, 18, 6).mean(axis=1)
    assert len(m) == len(expect) - 1
    np.testing.assert_allclose(m, expect[:-1], rtol=0, atol=1e-12)
    # stamped at the mean time of the 18 samples: first + 8.5 sample periods
    t_expect = 10**18 + np.round((np.arange(len(m)) * 18 + 8.5) * 1e9 / 9000).astype(np.int64)
    assert np.abs(t - t_expect).max() <= 1


def test_decimator_keeps_the_rate_when_the_ratio_is_not_an_integer():
    w = np.arange(9000 * 3 * 6, dtype=float).reshape(-1, 6)
    dec = BlockMeanDecimator(700.0)                       # 12.857 samples per point
    t = np.concatenate([dec.add(*b)[0] for b in blocks_of(w, 900)])
    span_s = (t[-1] - t[0]) / 1e9
    assert (len(t) - 1) / span_s == pytest.approx(700.0, rel=1e-3)
    assert np.all(np.diff(t) > 0)


def test_decimator_bins_on_the_device_rate_not_the_host_timeline_rate():
    """A device 0.5 % fast on the host timeline (9045 Hz as mapped, 9000 Hz nominal): the bins
    stay 18 samples of the device counter; rounding the mapped rate would make them 18.09."""
    w = np.arange(9000 * 2 * 6, dtype=float).reshape(-1, 6)
    dec = BlockMeanDecimator(500.0)
    ms = [dec.add(t0, 9045.0, first, blk, 9000.0)[1] for t0, _, first, blk in blocks_of(w, 900, rate=9045.0)]
    m = np.concatenate(ms)
    np.testing.assert_allclose(m, w.reshape(-1, 18, 6).mean(axis=1)[:len(m)], rtol=0, atol=1e-9)


def test_decimator_closes_a_bin_at_a_gap():
    dec = BlockMeanDecimator(500.0)
    w = np.ones((10, 6))
    assert len(dec.add(10**18, 9000.0, 0, w)[0]) == 0       # bin 0 open with 10 samples
    t, m = dec.add(10**18 + 10**9, 9000.0, 9000, 2 * w)      # 8990 samples lost
    assert len(t) == 1 and np.all(m == 1.0)                 # the partial bin, not mixed with 2s
    with pytest.raises(ValueError, match='positive'):
        BlockMeanDecimator(0.0)


def msg_fields(text: str) -> list[tuple[str, str]]:
    """(type, name[=const]) of a .msg text, comments and blank lines dropped, package prefix of
    the type removed (a .msg may write `TrialSpec` for `flap_msgs/TrialSpec`)."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            typ, rest = line.split(None, 1)
            out.append((typ.split('/')[-1], re.sub(r'\s+', '', rest)))
    return out


def split_definition(text: str) -> dict[str, str]:
    """{type: definition} of a concatenated ros2msg schema ('' = the top-level type)."""
    parts = re.split(r'^={80}\n', text, flags=re.M)
    out = {'': parts[0]}
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        assert head.startswith('MSG: '), head
        out[head[5:].strip()] = body
    return out


def check_schema_against_msg_files(msgtype: str, text: str) -> None:
    """The schema's top-level fields and every flap_msgs dependency equal our .msg files, and
    every complex field type has its own section (the full definition)."""
    sections = split_definition(text)
    named = {msgtype.replace('/msg/', '/'): sections['']}
    named.update({k: v for k, v in sections.items() if k})
    for name, body in named.items():
        pkg, typ = name.split('/')
        if pkg == 'flap_msgs':
            assert msg_fields(body) == msg_fields((MSG_DIR / f'{typ}.msg').read_text()), name
        for ftype, _ in msg_fields(body):
            base = ftype.split('[')[0]
            if base[0].isupper():
                assert any(k.split('/')[-1] == base for k in named), f'{name}: no section for {base}'


def test_schemas_are_the_full_definitions_of_our_msg_files():
    schemas = Ros2MsgSchemas()
    for spec in (*served_channels(True), PREVIEW):
        text = schemas.definition(spec.msgtype)
        check_schema_against_msg_files(spec.msgtype, text)
        # an independent parser reads it back
        assert spec.msgtype in get_types_from_msg(text, spec.msgtype)
    with pytest.raises(SchemaError, match='no message definition'):
        schemas.definition('flap_msgs/msg/NoSuchType')


def _paths(obj):
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in ('value', 'topicPath', 'topicToRender') and isinstance(v, str) and v.startswith('/'):
                yield v
            else:
                yield from _paths(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _paths(v)


def test_layout_references_only_served_topics_and_real_fields():
    layout = json.loads(LAYOUT.read_text())
    served = {s.topic: s.msgtype for s in (*served_channels(True), PREVIEW)}
    store = rosbags_store()
    scripts = {}                                 # user scripts: output topic -> input topics
    for node in layout['userNodes'].values():
        code = node['sourceCode']
        out = re.search(r'export const output = "([^"]+)"', code).group(1)
        inputs = re.search(r'export const inputs = \[([^\]]*)\]', code).group(1)
        scripts[out] = re.findall(r'"(/[^"]+)"', inputs)
        assert len(scripts[out]) == 1 and scripts[out][0] in served, (out, scripts[out])
        fields = dict(store.fielddefs[served[scripts[out][0]]][1])
        for field in re.findall(r'\bm\.(\w+)', code):   # the script reads real fields of its input
            assert field in fields, f'user script {out}: {served[scripts[out][0]]} has no field {field}'
    panels = set(layout['configById'])

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(panels)
    seen = set()
    for path in _paths(layout['configById']):
        topic = re.match(r'(/[A-Za-z0-9_/]+?)(?=[.{]|$)', path).group(1)
        if topic in scripts:
            seen.update(scripts[topic])
            continue
        assert topic in served, path
        seen.add(topic)
        fields = re.sub(r'\{[^}]*\}', '', path[len(topic):]).lstrip('.')
        msgtype = served[topic]
        for name in filter(None, fields.split('.')):
            defs = dict((f[0], f) for f in store.fielddefs[msgtype][1])
            assert name in defs, f'{path}: {msgtype} has no field {name}'
            kind = defs[name][1]
            msgtype = kind[1] if kind[0].name == 'NAME' else msgtype
    for topic in ('/ft/wrench_preview', '/motor/state', '/sweep/status', '/analysis/trial_result',
                  '/analysis/stability', '/diagnostics'):
        assert topic in seen, topic
