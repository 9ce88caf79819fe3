"""Checked when read: chunks carry CRC32s, flap-analyze names the segment and the trial of a
chunk that fails its check, and mcapfast refuses impossible offsets instead of wrapping them."""
import csv
import math
import struct

import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapReader

from flap_analysis.cli.analyze import main
from flap_bag import chunkcrc
from flap_bag.mcapfast import CorruptChunk, eligible_chunks, read_chunk
from support.synthetic import SetTruth, campaign_trials, write_campaign

from bagtools import read_segment
from test_bag_segments import FakeClock, make_bag, stream

SETS = {('half', 4.0, 0.0): SetTruth(-0.6, 0.0)}
ANGLES = [math.radians(a) for a in (-8, -4, 0, 4, 8)]


def chunk_crcs(path):
    reader = McapReader(path)
    reader.open()
    try:
        out = []
        with open(path, 'rb') as fh:
            for c in reader.chunks:
                fh.seek(c.chunk_start_offset + chunkcrc.CRC_OFFSET)
                out.append(int.from_bytes(fh.read(4), 'little'))
        return out
    finally:
        reader.close()


def test_the_recorder_writes_a_crc_in_every_chunk(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock)
    bag.open()
    stream(bag, clock, 0, 3000)
    bag.flush()                         # a chunk per flush, the last one at close
    stream(bag, clock, 3000, 500)
    bag.close()
    (seg,) = sorted((tmp_path / 'run').glob('*.mcap'))
    crcs = chunk_crcs(seg)
    assert len(crcs) >= 2 and all(crcs), crcs
    assert len(read_segment(seg)['/ft/wrench']) == 3500     # rosbags verifies them as it reads


@pytest.fixture
def crc_writer(monkeypatch):
    """Bags written through rosbags' Writer (the synthetic campaign) get the recorder's CRCs."""
    real_open = Writer.open

    def open_with_crc(self):
        real_open(self)
        chunkcrc.install(self)
    monkeypatch.setattr(Writer, 'open', open_with_crc)


def test_a_flipped_byte_in_a_chunk_is_named_with_its_segment_and_trial(tmp_path, capsys, crc_writer):
    bag = tmp_path / 'night'
    trials = campaign_trials(SETS, ANGLES, SetTruth(0.2, 0.0), n_wingbeats=6, glide_s=1.0, with_body=False)
    write_campaign(bag, trials, rate_hz=3000)               # several chunks
    (seg,) = [p for p in bag.iterdir() if p.suffix == '.mcap']
    reader = McapReader(seg)
    reader.open()
    chunks = sorted(reader.chunks, key=lambda c: c.chunk_start_offset)
    reader.close()
    assert len(chunks) == 3 and all(chunk_crcs(seg))
    victim = chunks[1]
    data = bytearray(seg.read_bytes())
    at = victim.chunk_start_offset + 9 + 40 + len(victim.compression) + victim.compressed_size // 2
    data[at] ^= 0x10                                        # one bit of one sample
    seg.write_bytes(bytes(data))

    code = main([str(bag), '--out', str(tmp_path / 'o'), '--no-figures'])
    err = capsys.readouterr().err
    assert code == 0
    line = next((ln for ln in err.splitlines() if 'corrupt chunk' in ln), '')
    assert f'segment {seg.name}' in line and 'checksum' in line, err
    named = line.split('trial(s) affected: ')[1]
    ids = {t.spec.trial_id for t in trials}
    # this chunk holds two whole trials, their events included: the ones around it are named
    assert 'after half-U4-f0-a-4.0-wings and before half-U4-f0-a+8.0-wings' in named, line
    with open(tmp_path / 'o' / 'trials.csv') as fh:
        reduced = {r['trial_id'] for r in csv.DictReader(fh)}
    assert reduced and reduced < ids, 'the other trials are still reduced'
    # a flip in the last chunk (the last trial, events and all)
    bag = tmp_path / 'night2'
    write_campaign(bag, trials, rate_hz=3000)
    seg = bag / 'night2.mcap'
    data = bytearray(seg.read_bytes())
    data[chunks[2].chunk_start_offset + 9 + 40 + chunks[2].compressed_size // 2] ^= 0x10
    seg.write_bytes(bytes(data))
    main([str(bag), '--out', str(tmp_path / 'o2'), '--no-figures'])
    line = next(ln for ln in capsys.readouterr().err.splitlines() if 'corrupt chunk' in ln)
    assert line.endswith('those after half-U4-f0-a+4.0-wings and before the end of the bag'), line


def test_mcapfast_refuses_an_offset_that_would_wrap(tmp_path):
    """A MessageIndex entry >= 2^63 became negative in the int64 cast (here: pointing, from the
    end, at another message of the chunk) and passed the range check; only a garbled length read
    through the misaligned uint64 view stopped it, with 'does not match'. Now: refused by value."""
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock)
    bag.open()
    stream(bag, clock, 0, 100)
    bag.close()
    (seg,) = sorted((tmp_path / 'run').glob('*.mcap'))
    reader = McapReader(seg)
    reader.open()
    chunk = eligible_chunks(reader)[0]
    wrench = next(c.id for c in reader.connections if c.topic == '/ft/wrench')
    where = chunk.message_index_offsets[wrench]
    reader.close()
    data = bytearray(seg.read_bytes())
    first, second = (where + 15 + 16 * i + 8 for i in (0, 1))
    off2 = struct.unpack_from('<Q', data, second)[0]
    struct.pack_into('<Q', data, first, 2**64 - (chunk.uncompressed_size - off2))   # == off2 - size
    seg.write_bytes(bytes(data))
    reader = McapReader(seg)
    reader.open()
    try:
        chunk = eligible_chunks(reader)[0]
        with pytest.raises(CorruptChunk, match='past the end of its chunk'):
            read_chunk(reader, chunk, {wrench}, set())
    finally:
        reader.close()


def test_mcapfast_refuses_a_chunk_past_the_end_of_the_file(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock)
    bag.open()
    stream(bag, clock, 0, 100)
    bag.close()
    (seg,) = sorted((tmp_path / 'run').glob('*.mcap'))
    reader = McapReader(seg)
    reader.open()
    try:
        chunk = eligible_chunks(reader)[0]._replace(compressed_size=2**63 + 1)
        with pytest.raises(CorruptChunk, match='impossible offset'):
            read_chunk(reader, chunk, set(), set())
    finally:
        reader.close()
