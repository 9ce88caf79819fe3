"""flap_bag.rosbags_adapter: the one place that uses rosbags' internals, checked against the pin.

The first test is the alarm: it fails the moment the installed rosbags, the pin in
requirements.txt and the version the adapter was read from are not all the same. Re-read the
internals listed in the adapter's docstring for the new version, then move all three together.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from flap_bag import rosbags_adapter as ra
from support.synthetic import SetTruth, campaign_trials, write_campaign

ROOT = Path(__file__).resolve().parents[2]


def _pinned() -> str:
    text = (ROOT / 'requirements.txt').read_text(encoding='utf-8')
    m = re.search(r'^rosbags==([^\s#]+)', text, re.M)
    assert m, 'requirements.txt must pin rosbags exactly (rosbags==X.Y.Z)'
    return m.group(1)


def test_the_pinned_rosbags_is_the_one_the_adapter_was_checked_against():
    pinned = _pinned()
    assert pinned == ra.TESTED_VERSION, (
        f'requirements.txt pins rosbags {pinned} but flap_bag.rosbags_adapter was checked against '
        f'{ra.TESTED_VERSION}: re-check every internal the adapter lists, then update TESTED_VERSION')
    assert ra.VERSION == pinned, (
        f'rosbags {ra.VERSION} is installed, {pinned} is pinned: the fast bag paths are OFF '
        '(make setup installs the pin)')
    assert ra.FAST


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    sets = {('half', 4.0, 3.0): SetTruth(-0.8, 0.01)}
    trials = campaign_trials(sets, [math.radians(a) for a in (-4, 0, 4)], SetTruth(0.2, 0.0),
                             n_wingbeats=4, glide_s=0.5)
    path = tmp_path_factory.mktemp('adapter') / 'bag'
    write_campaign(path, trials, rate_hz=1000, seed=3)
    return path


def test_the_reading_internals_are_where_the_adapter_looks(bag):
    from rosbags.rosbag2 import Reader
    from flap_bag.mcapfast import eligible_chunks, read_chunk
    with Reader(bag) as reader:
        storages = ra.reader_storages(reader)
        assert storages, 'rosbags Reader.storage moved'
        for st in storages:
            chunks = ra.mcap_chunks(st)
            assert chunks, 'the MCAP storage no longer exposes its chunk index (storage.chunks)'
            assert ra.mcap_file(st).seekable()
            assert ra.storage_connections(st) and ra.storage_path(st).endswith('.mcap')
            wrench = {c.id for c in ra.storage_connections(st) if c.topic == '/ft/wrench'}
            items = [read_chunk(st, c, wrench, set()) for c in eligible_chunks(st)]
            assert sum(i.wrench_t_ns.size for i in items) > 0      # decompress() and the index both worked
    assert ra.cache_qos_parsing()
    from rosbags.rosbag2 import storage_mcap
    assert getattr(storage_mcap.get_qos, 'flap_cached', False)


def test_the_writing_internals_are_where_the_adapter_looks(tmp_path):
    from flap_bag.typestore import flap_typestore
    from rosbags.rosbag2 import StoragePlugin, Writer
    with Writer(tmp_path / 'w', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        assert ra.mcap_chunk_hooks(writer) is not None, 'the MCAP writer chunk moved'
        store = flap_typestore()
        conn = writer.add_connection('/x', 'std_msgs/msg/String', typestore=store)
        msg = store.types['std_msgs/msg/String'](data='hello')
        writer.write(conn, 1, store.serialize_cdr(msg, 'std_msgs/msg/String'))
        ra.flush_writer(writer, 'mcap', fsync=True)
        size = (tmp_path / 'w' / 'w.mcap').stat().st_size
        assert size > 0 and b'hello' in (tmp_path / 'w' / 'w.mcap').read_bytes()


def test_another_rosbags_falls_back_to_the_public_paths(bag, monkeypatch):
    """With FAST off (as on an unchecked rosbags) the reader takes rosbags' per-message path and
    gives the same trials; no chunk CRC or QoS cache is installed."""
    from rosbags.rosbag2 import Reader
    from flap_analysis.bagreader import ContractReader
    from flap_analysis.reduction import reduce_trial

    def rows():
        reader = ContractReader([str(bag)])
        out = {w.trial_id: reduce_trial(w) for _, w in reader.windows()}
        assert reader.issues == []
        return out
    fast = rows()
    monkeypatch.setattr(ra, 'FAST', False)
    with Reader(bag) as reader:
        assert all(ra.mcap_chunks(st) is None for st in ra.reader_storages(reader))
    assert ra.cache_qos_parsing() is False

    def no_chunks(*a, **k):
        raise AssertionError('the chunk path was taken with FAST off')
    import flap_analysis.bagreader as bagreader
    monkeypatch.setattr(bagreader, 'read_chunk', no_chunks)
    slow = rows()
    assert fast.keys() == slow.keys() and fast
    for tid in fast:
        assert fast[tid] == slow[tid], tid


def test_a_missing_internal_is_an_error_naming_the_pin():
    class Storage:
        chunk = None
        bio = None

    class W:
        storage = Storage()
    with pytest.raises(ra.RosbagsInternalsError, match=f'rosbags=={re.escape(ra.TESTED_VERSION)}'):
        ra.flush_writer(W(), 'mcap', fsync=False)
