"""flap-monitor: a terminal view of the running experiment over DDS (same ROS_DOMAIN_ID).

Shows sweep progress (/sweep/status), DAQ rate and drops (/ft/status), the last trial
(/analysis/trial_result) and the live slope table vs QSBE (/analysis/stability), refreshed every
--period s; with --results DIR it also rewrites DIR/slope_vs_st.png every --plot-period s.
--once collects for --wait s, prints one snapshot (and the PNG) and exits.
--namespace /rig1 (or --ros-args -r __ns:=/rig1) watches the rig in that namespace.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor

from flap_common.ros.namespace import add_namespace_option, parse_with_ros_args

from flap_analysis.monitor_state import MonitorState
from flap_analysis.ros.monitor_node import MonitorNode, spin_for

PLOT_NAME = 'slope_vs_st.png'


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flap-monitor', description=__doc__.split('\n\n')[0])
    p.add_argument('--once', action='store_true', help='print one snapshot after --wait s and exit')
    p.add_argument('--wait', type=float, default=3.0, help='seconds to listen before the --once snapshot')
    p.add_argument('--period', type=float, default=1.0, help='screen refresh period [s]')
    p.add_argument('--results', type=Path, default=None, metavar='DIR',
                   help=f'write DIR/{PLOT_NAME} (slope vs St with QSBE) periodically')
    p.add_argument('--plot-period', type=float, default=10.0, help='PNG refresh period [s]')
    p.add_argument('--no-clear', action='store_true', help='append snapshots instead of redrawing the screen')
    add_namespace_option(p)
    return p


def _plot(state: MonitorState, results: Optional[Path]) -> Optional[str]:
    if results is None or not state.slopes:
        return None
    from flap_analysis import qsbe
    from flap_analysis.monitor_plot import write_slope_plot
    rig = state.rig or {}
    try:
        amplitude = float(rig.get('amplitude_rad', qsbe.DEFAULT_AMPLITUDE_RAD))
        span_ratio = float(rig['span_m']) / float(rig['tip_radius_m']) if rig else qsbe.DEFAULT_SPAN_RATIO
        return str(write_slope_plot(state.slope_rows(), results / PLOT_NAME, amplitude, span_ratio))
    except (OSError, ValueError, KeyError) as exc:
        return f'(plot not written: {exc})'


def main(argv: Optional[Sequence[str]] = None) -> int:
    args, ros_args = parse_with_ros_args(_parser(), argv)
    for name in ('wait', 'period', 'plot_period'):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            print(f'flap-monitor: error: --{name.replace("_", "-")} must be a positive number of seconds',
                  file=sys.stderr)
            return 2
    if args.results is not None:
        try:
            args.results.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f'flap-monitor: error: cannot create --results {args.results}: {exc}', file=sys.stderr)
            return 2
    rclpy.init(args=ros_args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {'now': False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    state = MonitorState()
    node = MonitorNode(state)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    clear = sys.stdout.isatty() and not args.no_clear
    try:
        if args.once:
            spin_for(executor, args.wait)
            sys.stdout.write(state.render())
            note = _plot(state, args.results)
            if note:
                sys.stdout.write(f'plot: {note}\n')
            return 0
        last_plot = 0.0
        while not stop['now'] and rclpy.ok():
            spin_for(executor, args.period)
            text = state.render()
            if time.monotonic() - last_plot >= args.plot_period:
                note = _plot(state, args.results)
                last_plot = time.monotonic()
                if note:
                    text += f'plot: {note}\n'
            sys.stdout.write(('\x1b[H\x1b[2J' if clear else '\n') + text)
            sys.stdout.flush()
        return 0
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
