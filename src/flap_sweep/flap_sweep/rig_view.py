"""The sweep's view of the rig: the latest message of each rig topic and when it came.

Pure (no rclpy): the sweep node's subscriptions ``put`` each message here; the step runners
(flap_sweep.rig_steps) and the suspenders (``snapshot``) read it. Two clocks are injected: a
steady clock in seconds (``now``: ages, timeouts, settle times) and the stamp clock in int ns
(``now_ns``: the ROS clock the window's START/END are stamped with). A test drives both by hand
(``ManualClock``): no rclpy, no sleeps.

Beside the latest messages it holds what is accumulated from them: the /ft/status sample
counters (``counter``), the wind-on offset captures fed by /ft/wrench_block (``offset_captures``),
the windows the recorder confirmed on /recorder/trials (``recorder_closed``), how far it has
written the samples (``recorder_progress``, from /recorder/disk) and the live
analysis's "answer known" per window on /analysis/window_stop (``window_stops``, issue 27).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

from flap_sweep.recorder_progress import RecorderProgress
from flap_sweep.suspenders import RigSnapshot
from flap_sweep.window import SampleCounter

MOTOR = 'motor'              # flap_msgs/WingState on /motor/state
TUNNEL = 'tunnel'            # flap_msgs/TunnelState on /tunnel/state
FT_STATUS = 'ft_status'      # flap_msgs/DaqStatus on /ft/status
TARE_OFFSETS = 'offsets'     # TareOffsets, from /ft/tare_offsets
WINGBEAT = 'wingbeat'        # flap_msgs/Wingbeat on /motor/wingbeat (while a window is open)


@dataclass(frozen=True)
class TareOffsets:
    """The DAQ's tare offsets (Fx, Fy, Fz, Tx, Ty, Tz) and their stamp [ns]."""
    values: tuple[float, ...]
    stamp_ns: Optional[int]


@dataclass(frozen=True)
class WindowStop:
    """/analysis/window_stop: the answer of (sweep_id, trial_id) is known after ``n_wingbeats``
    whole wingbeats, the last completed by the mark ``stamp_ns``."""
    sweep_id: str
    trial_id: str
    stamp_ns: int
    n_wingbeats: int
    reason: str                 # 'se_target' | 'max_wingbeats'
    se: float
    se_target: float
    unit: str                   # 'cm_le' | 'N m'

    def describe(self) -> str:
        """Why the window ends, for END and the journal."""
        if self.reason == 'se_target':
            what = 'se_cm' if self.unit == 'cm_le' else 'se_moment_nm'
            return f'{what} {self.se:.3g} <= {self.se_target:.3g} after {self.n_wingbeats} wingbeats'
        return f'{self.reason} after {self.n_wingbeats} wingbeats (se {self.se:.3g} {self.unit})'


class ManualClock:
    """A steady clock and a stamp clock a test moves by hand: ``advance(seconds)``."""

    def __init__(self, t_s: float = 1000.0, stamp_ns: int = 1_000_000_000) -> None:
        self.t_s, self.stamp_ns = float(t_s), int(stamp_ns)

    def advance(self, seconds: float) -> None:
        self.t_s += seconds
        self.stamp_ns += int(round(seconds * 1e9))

    def now(self) -> float:
        return self.t_s

    def now_ns(self) -> int:
        return self.stamp_ns


@dataclass
class RigView:
    """The latest messages and their arrival times on the injected steady ``clock``."""
    clock: Callable[[], float] = time.monotonic
    stamp_clock: Callable[[], int] = time.time_ns
    counter: SampleCounter = field(default_factory=SampleCounter)
    offset_captures: list = field(default_factory=list)
    recorder_closed: set = field(default_factory=set)    # (sweep_id, trial_id, END stamp ns)
    recorder_held: set = field(default_factory=set)      # the same, held while the recorder restarts
    recorder_progress: RecorderProgress = field(default_factory=RecorderProgress)   # /recorder/disk
    window_stops: dict = field(default_factory=dict)     # (sweep_id, trial_id) -> WindowStop
    _latest: dict = field(default_factory=dict)          # topic -> (message, arrival time [s])

    def now(self) -> float:
        """The steady clock [s]."""
        return self.clock()

    def now_ns(self) -> int:
        """The stamp clock [ns] (the ROS clock of the node)."""
        return self.stamp_clock()

    def put(self, topic: str, msg: Any) -> None:
        """``msg`` arrived on ``topic`` now."""
        self._latest[topic] = (msg, self.clock())

    def latest(self, topic: str) -> Any:
        """The latest message of ``topic``, or None if none arrived."""
        entry = self._latest.get(topic)
        return entry[0] if entry else None

    def received_at(self, topic: str) -> float:
        """When the latest message of ``topic`` arrived [s, steady clock]; 0.0 if never."""
        entry = self._latest.get(topic)
        return entry[1] if entry else 0.0

    def age(self, topic: str) -> Optional[float]:
        """Seconds since the latest message of ``topic``; None if none arrived."""
        entry = self._latest.get(topic)
        return None if entry is None else self.clock() - entry[1]

    def fresh_since(self, topic: str, t_s: float) -> bool:
        """A message of ``topic`` arrived after ``t_s`` (steady clock)."""
        entry = self._latest.get(topic)
        return entry is not None and entry[1] > t_s

    @property
    def motor(self) -> Any:
        return self.latest(MOTOR)

    @property
    def tunnel(self) -> Any:
        return self.latest(TUNNEL)

    @property
    def ft_status(self) -> Any:
        return self.latest(FT_STATUS)

    @property
    def offsets(self) -> Optional[TareOffsets]:
        return self.latest(TARE_OFFSETS)

    def snapshot(self, wind_hold_mps: Optional[float] = None, wingbeat_period_s: float = 0.0,
                 window_opened_s: Optional[float] = None) -> RigSnapshot:
        """What the suspenders judge. ``window_opened_s``: when the flapping window being recorded
        opened (None: no such window, no wingbeat check); ``wingbeat_period_s``: its period."""
        ft, ms, ts = self.ft_status, self.motor, self.tunnel
        gap = None
        if window_opened_s is not None:
            gap = self.clock() - max(window_opened_s, self.received_at(WINGBEAT))
        return RigSnapshot(
            ft_status_age_s=self.age(FT_STATUS), ft_ok=ft.ok if ft else True,
            ft_saturated=ft.saturated if ft else False, ft_message=ft.message if ft else '',
            tunnel_age_s=self.age(TUNNEL), wind_speed_mps=ts.wind_speed_mps if ts else 0.0,
            tunnel_fault=getattr(ts, 'fault', '') if ts else '',
            motor_age_s=self.age(MOTOR), motor_mode=ms.mode if ms else 0,
            motor_fault=ms.fault if ms else '', wind_hold_mps=wind_hold_mps,
            wingbeat_gap_s=gap, wingbeat_period_s=wingbeat_period_s if gap is not None else 0.0)
