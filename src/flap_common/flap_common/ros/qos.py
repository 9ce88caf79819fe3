"""QoS profiles of the flap graph: one per kind of traffic (docs/qos.md: who reads what, and
what a slow reader costs).

- SENSOR_DATA: the per-sample live stream /ft/wrench (9 kHz), for viewers (``ros2 topic
  echo``, rqt_plot, PlotJuggler, Foxglove): best effort, shallow, as REP 2003's sensor-data
  profile. A best-effort writer never waits for a reader, so no viewer -- slow, suspended or
  dead -- can throttle it; a slow viewer loses samples itself, nobody else does. A *reliable*
  reader does not match it (rclpy says "incompatible QoS"): subscribe with this profile or
  ``rclpy.qos.qos_profile_sensor_data``.
- blocks(): the lossless path /ft/wrench_block (the same samples, ~10 messages/s): reliable, with
  ``BLOCK_HISTORY_S`` of history on the writer, so a reader stalled that long (the recorder, the
  live analysis, a SIGSTOP, CPU starvation) catches up; one that falls further behind loses the
  oldest blocks, sees the gap in ``first_index`` and reports exactly what it lost. At 10
  messages/s a stalled reliable reader cannot slow the writer (it throttles per message).
- SENSOR: reliable with a 10 s history in samples (90000): the reader side of the lossless path
  where a reader wants depth counted in samples; it no longer matches /ft/wrench.
- viewer(profile): the reader side for anything that only watches high-rate traffic (Foxglove's
  /ft/wrench_block, /motor/state, /ft/status ...): best effort, so it costs its writer nothing.
- STATE: periodic state where only the newest matters (motor state, tunnel state).
- EVENTS: sparse, must-arrive messages (trial events, wingbeats, results).
- LATCHED: configuration every late joiner and every bag must see (rig description,
  tare offsets, sweep status): reliable + transient local, depth 1.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# 0.11 s at 9 kHz: a viewer's executor may fall that far behind a burst (the DAQ publishes a
# read, ~270 samples, at once) before its own history drops samples; REP 2003's depth 5 would
# keep only 5 of each burst
SENSOR_DATA_DEPTH = 1000
BLOCK_HISTORY_S = 30.0     # longer than any stall the lossless readers must survive (10 s tested)

SENSOR_DATA = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=SENSOR_DATA_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=90000,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

STATE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def viewer(profile: QoSProfile) -> QoSProfile:
    """``profile`` as a reader that must never hold its writer back (a viewer, Foxglove): best
    effort, same history and durability. A best-effort reader matches a reliable writer, and
    the writer never waits for it or repairs for it."""
    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT, durability=profile.durability)


def blocks(block_rate_hz: float, seconds: float = BLOCK_HISTORY_S) -> QoSProfile:
    """The lossless /ft/wrench_block profile: reliable, a history of ``seconds`` of blocks at
    ``block_rate_hz`` (not 90000 messages: a stalled reader must not cost gigabytes)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(10, int(round(seconds * block_rate_hz))),
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
