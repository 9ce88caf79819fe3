"""QoS profiles of the flap graph: one per kind of traffic.

- SENSOR: high-rate samples that must not be lost (F/T at 9 kHz). Reliable with a 10 s
  history (90000 samples at 9 kHz) on both sides: a reliable writer drops what falls out of
  its own history, so the writer's depth is what lets a stalled reader catch up; volatile.
- STATE: periodic state where only the newest matters (motor state, tunnel state).
- EVENTS: sparse, must-arrive messages (trial events, wingbeats, results).
- LATCHED: configuration every late joiner and every bag must see (rig description,
  tare offsets, sweep status): reliable + transient local, depth 1.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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


def blocks(block_rate_hz: float, seconds: float = 10.0) -> QoSProfile:
    """SENSOR for batched samples (/ft/wrench_block): the history holds ``seconds`` of blocks,
    not 90000 messages (a stalled reader must not cost gigabytes of history)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(10, int(round(seconds * block_rate_hz))),
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
