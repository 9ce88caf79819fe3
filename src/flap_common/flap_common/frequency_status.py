"""A topic's rate against its expected bounds, as diagnostic_updater's FrequencyStatus reports it
(same keys, levels and messages), without rclpy: feed it event counts, ask for the status."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from flap_common.codes import DiagnosticLevel

OK, WARN, ERROR = DiagnosticLevel.OK, DiagnosticLevel.WARN, DiagnosticLevel.ERROR


@dataclass(frozen=True)
class FrequencyBounds:
    """Acceptable rate: [min_hz (1 - tolerance), max_hz (1 + tolerance)] over ``window_size``
    status periods (diagnostic_updater.FrequencyStatusParam)."""
    min_hz: float
    max_hz: float
    tolerance: float = 0.1
    window_size: int = 5

    def __post_init__(self) -> None:
        if not (0 < self.min_hz <= self.max_hz) or self.tolerance < 0 or self.window_size < 1:
            raise ValueError(f'frequency bounds: need 0 < min_hz <= max_hz, tolerance >= 0, '
                             f'window_size >= 1; got {self}')


class FrequencyStatus:
    """Events counted against time; ``status(now_s)`` once per diagnostics period."""

    def __init__(self, bounds: FrequencyBounds, now_s: float) -> None:
        self.bounds = bounds
        self.count = 0
        self._hist: deque = deque([(now_s, 0)], maxlen=bounds.window_size)

    def tick(self, n: int = 1) -> None:
        self.count += int(n)

    def set_total(self, total: int) -> None:
        """The running total of events (a counter the caller keeps)."""
        self.count = int(total)

    def status(self, now_s: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, values) over the window; the window moves on one period."""
        t0, n0 = self._hist[0]
        self._hist.append((now_s, self.count))
        events, window = self.count - n0, now_s - t0
        freq = events / window if window > 0 else 0.0
        b = self.bounds
        lo, hi = b.min_hz * (1 - b.tolerance), b.max_hz * (1 + b.tolerance)
        if events == 0:
            level, message = ERROR, 'No events recorded.'
        elif freq < lo:
            level, message = WARN, 'Frequency too low.'
        elif freq > hi:
            level, message = WARN, 'Frequency too high.'
        else:
            level, message = OK, 'Desired frequency met'
        values = {'Events in window': str(events), 'Events since startup': str(self.count),
                  'Duration of window (s)': f'{window:.6f}', 'Actual frequency (Hz)': f'{freq:.6f}'}
        if b.min_hz == b.max_hz:
            values['Target frequency (Hz)'] = f'{b.min_hz:.6f}'
        values['Minimum acceptable frequency (Hz)'] = f'{lo:.6f}'
        values['Maximum acceptable frequency (Hz)'] = f'{hi:.6f}'
        return level, message, values
