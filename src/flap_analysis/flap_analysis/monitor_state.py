"""What flap-monitor shows: the latest sweep status, DAQ status, trial result and slope table.

Pure: messages arrive as plain dicts (field name -> value, nested messages as dicts), so the
view can be tested and rendered without ROS. Slopes are per radian on the topics and shown per
degree, as the paper does. /analysis/stability brings the sets that changed; the latched
/analysis/stability_table brings the whole table to a monitor that joins late. Both carry each
set's change stamp, so whichever arrives first, the newer content of a set wins.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

from flap_common.timeutil import NS

DEG = math.pi / 180.0
SlopeKey = tuple[str, float, float]


def _num(x: Any, fmt: str, width: int = 0) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return '-'.rjust(width)
    return ('-' if not math.isfinite(v) else format(v, fmt)).rjust(width)


def _age(t: Optional[float], now: float) -> str:
    if t is None:
        return 'never'
    dt = max(0.0, now - t)
    return f'{dt:.0f} s ago' if dt < 120 else f'{dt / 60:.0f} min ago'


def _stamp_ns(msg: Mapping[str, Any]) -> int:
    stamp = (msg.get('header') or {}).get('stamp') or {}
    return int(stamp.get('sec', 0)) * NS + int(stamp.get('nanosec', 0))


def _slope_key(msg: Mapping[str, Any]) -> SlopeKey:
    return (str(msg['body_config']), float(msg['wind_speed_mps']), float(msg['frequency_hz']))


def _eta(seconds: float) -> str:
    if not math.isfinite(seconds) or seconds < 0:
        return '-'
    h, rem = divmod(int(seconds), 3600)
    return f'{h}h{rem // 60:02d}m' if h else f'{rem // 60}m{rem % 60:02d}s'


@dataclass
class MonitorState:
    """Latest state of the experiment as seen on the graph."""

    sweep: Optional[dict] = None
    daq: Optional[dict] = None
    trial: Optional[dict] = None
    rig: Optional[dict] = None
    slopes: dict = field(default_factory=dict)       # (config, U, f) -> StabilitySlope dict
    seen: dict = field(default_factory=dict)         # what -> wall time last received
    n_trials: int = 0
    n_invalid: int = 0

    def on_sweep_status(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        self.sweep = dict(msg)
        self.seen['sweep'] = time.time() if now is None else now

    def on_daq_status(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        self.daq = dict(msg)
        self.seen['daq'] = time.time() if now is None else now

    def on_trial_result(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        self.trial = dict(msg)
        self.n_trials += 1
        self.n_invalid += 0 if msg.get('valid', True) else 1
        self.seen['trial'] = time.time() if now is None else now

    def on_stability(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        key = _slope_key(msg)
        old = self.slopes.get(key)
        if old is None or _stamp_ns(msg) >= _stamp_ns(old):
            self.slopes[key] = dict(msg)
        self.seen['stability'] = time.time() if now is None else now

    def on_stability_table(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        """The full table: every set in it (unless a newer message for it came already); sets
        not in it that are older than the table no longer exist."""
        rows = list(msg.get('slopes') or [])
        for row in rows:
            self.on_stability(row, now)
        keep = {_slope_key(r) for r in rows}
        made = _stamp_ns(msg)
        for key in [k for k, v in self.slopes.items() if k not in keep and _stamp_ns(v) <= made]:
            del self.slopes[key]

    def on_rig(self, msg: Mapping[str, Any], now: Optional[float] = None) -> None:
        self.rig = dict(msg)
        self.seen['rig'] = time.time() if now is None else now

    def slope_rows(self) -> list[dict]:
        return [self.slopes[k] for k in sorted(self.slopes)]

    # ----- text view ----------------------------------------------------------------------
    def render(self, now: Optional[float] = None, width: int = 110) -> str:
        now = time.time() if now is None else now
        lines = [f'flap-monitor  {time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(now))} UTC']
        lines += self._sweep_lines(now) + self._daq_lines(now) + self._trial_lines(now)
        lines += self._slope_lines(now)
        return '\n'.join(line[:width] for line in lines) + '\n'

    def _sweep_lines(self, now: float) -> list[str]:
        s = self.sweep
        if s is None:
            return ['Sweep   no /sweep/status yet']
        state = s.get('state', '?') + (' PAUSED' if s.get('paused') else '')
        if s.get('suspend_reason'):
            state += f' (held: {s["suspend_reason"]})'
        n, done = int(s.get('n_trials', 0)), int(s.get('n_completed', 0))
        pct = f'{100.0 * done / n:.0f}%' if n else '-'
        out = [f'Sweep   {s.get("sweep_id", "")}  {state}  trial {int(s.get("trial_index", 0)) + 1}/{n}  '
               f'done {done} ({pct})  ETA {_eta(float(s.get("eta_s", math.nan)))}  [{_age(self.seen.get("sweep"), now)}]']
        spec = s.get('spec') or {}
        if spec.get('trial_id'):
            out.append(f'        now: {spec.get("trial_id")}  {spec.get("body_config", "")}  '
                       f'U {_num(spec.get("wind_speed_mps"), ".2f")} m/s  f {_num(spec.get("frequency_hz"), ".2f")} Hz  '
                       f'alpha {_num(float(spec.get("pitch_rad", math.nan)) / DEG, "+.1f")} deg  '
                       f'{"wings on" if spec.get("wings_attached", True) else "body only"}')
        return out

    def _daq_lines(self, now: float) -> list[str]:
        d = self.daq
        if d is None:
            return ['DAQ     no /ft/status yet']
        loads = [float(x) for x in (d.get('load_fraction') or []) if math.isfinite(float(x))]
        health = 'OK' if d.get('ok', False) else 'FAULT'
        if d.get('saturated'):
            health += ' SATURATED'
        msg = f'  {d["message"]}' if d.get('message') else ''
        return [f'DAQ     {d.get("backend", "")} {d.get("sensor_serial", "")}  rate '
                f'{_num(d.get("effective_rate_hz"), ".0f")}/{_num(d.get("sample_rate_hz"), ".0f")} Hz  '
                f'samples {int(d.get("samples_total", 0))}  dropped {int(d.get("samples_dropped", 0))}  '
                f'load max {100 * max(loads, default=0.0):.0f}%  {health}{msg}  [{_age(self.seen.get("daq"), now)}]']

    def _trial_lines(self, now: float) -> list[str]:
        t = self.trial
        if t is None:
            return ['Trial   no /analysis/trial_result yet']
        spec = t.get('spec') or {}
        head = (f'Trial   {spec.get("trial_id", "")}  ({self.n_trials} seen, {self.n_invalid} invalid)  '
                f'[{_age(self.seen.get("trial"), now)}]')
        if not t.get('valid', True):
            return [head, f'        INVALID: {t.get("message", "")}']
        return [head, f'        St {_num(t.get("strouhal"), ".3f")}  CL {_num(t.get("cl"), ".4f")} '
                      f'+- {_num(t.get("cl_std"), ".4f")}  CD {_num(t.get("cd"), ".4f")} +- {_num(t.get("cd_std"), ".4f")}  '
                      f'CM_LE {_num(t.get("cm_le"), ".5f")} +- {_num(t.get("cm_le_std"), ".5f")}  '
                      f'{int(t.get("n_wingbeats_used", 0))} wingbeats'
                      + ('  body subtracted' if t.get('body_subtracted') else '')]

    def _slope_lines(self, now: float) -> list[str]:
        rows = self.slope_rows()
        if not rows:
            return ['Slopes  no /analysis/stability yet']
        out = [f'Slopes  dC_M_LE/dalpha per deg vs QSBE  [{_age(self.seen.get("stability"), now)}]',
               '  config   U m/s  f Hz     St   n     slope       SE   QSBE full  reduced  dev/SE  x_ac/c  sub  SE ok']
        for r in rows:
            out.append(
                f'  {str(r["body_config"])[:7]:<7}{_num(r["wind_speed_mps"], ".2f", 7)}{_num(r["frequency_hz"], ".2f", 6)}'
                f'{_num(r["strouhal"], ".3f", 7)}{int(r["n_angles"]):4d}'
                f'{_num(float(r["slope_per_rad"]) * DEG, ".5f", 10)}{_num(float(r["slope_se_per_rad"]) * DEG, ".5f", 9)}'
                f'{_num(float(r["qsbe_full_per_rad"]) * DEG, ".5f", 12)}{_num(float(r["qsbe_reduced_per_rad"]) * DEG, ".5f", 9)}'
                f'{_num(r["deviation_se"], "+.1f", 8)}{_num(r["x_ac_chord"], ".3f", 8)}'
                f'{"yes" if r.get("body_subtracted") else "no":>5}{"yes" if r.get("se_target_met") else "-":>7}')
        return out
