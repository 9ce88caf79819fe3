"""No reader can stall acquisition or the lossless stream: a SIGSTOPped, then kill -9'd
subscriber process of /ft/wrench (best effort) and /ft/wrench_block (reliable).

Measured from the node's own counters on /ft/status (rates by counting samples between
status stamps, never by timing a sleep): acquisition keeps its rate throughout, and so does the
lossless /ft/wrench_block path: nothing is dropped for publishing (the per-sample viewer stream
has its own thread and ring, issue 23; before, this reader slowed publishing to ~200-2000
messages/s and samples were dropped). The health rules for a slow or dropping publisher hold
whenever they apply.
"""
import os
import signal
import subprocess
import sys
from pathlib import Path

from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos

HERE = Path(__file__).resolve().parent
FS = 9000.0
NI_BUFFER_S = 2.0          # nidaqmx_backend's default buffer_s


def acquired_rate(a, b) -> float:
    dt = (b.header.stamp.sec - a.header.stamp.sec) + (b.header.stamp.nanosec - a.header.stamp.nanosec) / 1e9
    return (b.samples_acquired - a.samples_acquired) / dt


def lag_s(ref, s) -> float:
    """How far acquisition at status ``s`` is behind the device's rate since status ``ref`` [s]."""
    dt = (s.header.stamp.sec - ref.header.stamp.sec) + (s.header.stamp.nanosec - ref.header.stamp.nanosec) / 1e9
    return dt - (s.samples_acquired - ref.samples_acquired) / FS


def test_stopped_then_killed_subscriber_never_stalls_acquisition_or_the_blocks():
    from flap_msgs.msg import DaqStatus
    probe = Probe('stall_probe')
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    sub = None
    try:
        with NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': FS,
                                                  'publish_buffer_s': 3.0}) as node:
            sub = subprocess.Popen([sys.executable, str(HERE / 'subscriber_proc.py')],
                                   stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                   env=os.environ.copy(), start_new_session=True)
            for line in sub.stdout:        # Fast DDS may print its own warnings first
                if line.strip() == 'ready':
                    break
            else:
                raise AssertionError('the subscriber process exited before any sample')
            wait_for(lambda: len(status) >= 3, 30, '/ft/status')
            before = status[-1]
            os.kill(sub.pid, signal.SIGSTOP)
            n0 = len(status)
            wait_for(lambda: len(status) >= n0 + 8, 60, '/ft/status while the reader is stopped')
            stopped = status[n0:]
            os.kill(sub.pid, signal.SIGKILL)
            sub.wait(timeout=10)
            n1 = len(status)
            wait_for(lambda: len(status) >= n1 + 8, 60, '/ft/status after the reader was killed')
            killed = status[n1:]
            # acquisition never slowed down, whatever the publisher went through
            seq = [before] + stopped + killed
            assert acquired_rate(seq[0], seq[-1]) > 0.9 * FS
            # and never fell behind the device by more than a device buffer holds (the NI-DAQmx
            # backend's 2 s): a starved thread catches up, as on the real device, but a reader
            # that throttled acquisition would lag more and more (a rate over short windows
            # measures the machine's scheduling, not this)
            lag = [lag_s(before, s) for s in seq]
            assert max(lag) < NI_BUFFER_S, [round(x, 2) for x in lag]
            last = killed[-1]
            assert last.samples_dropped == 0 and last.stream_gaps == 0
            # every acquired sample is published, dropped-and-counted, or still in the ring
            held = last.samples_acquired - last.samples_total - last.samples_publish_dropped
            assert 0 <= held <= 3.0 * FS + FS / 5, held
            # when the published rate fell, the status said so (and /diagnostics ERROR with it)
            for s in stopped + killed:
                if s.effective_rate_hz < s.min_rate_fraction * FS:
                    assert not s.ok and 'below' in s.message
            for a, b in zip(seq, seq[1:]):                     # and while it dropped samples
                if b.samples_publish_dropped > a.samples_publish_dropped:
                    assert not b.ok and 'dropped for publishing' in b.message
            # the lossless path lost nothing to the stopped and the dead reader
            assert last.samples_publish_dropped == 0, last
            wait_for(lambda: status[-1].ok and status[-1].effective_rate_hz > 0.9 * FS, 120,
                     'the published rate at full rate after the kill')
            assert node.alive(), node.log()
    finally:
        if sub is not None and sub.poll() is None:
            os.kill(sub.pid, signal.SIGKILL)
            sub.wait(timeout=10)
        probe.close()
