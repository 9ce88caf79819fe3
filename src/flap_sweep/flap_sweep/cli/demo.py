"""flap-demo: the simulated wind-tunnel experiment end to end (what `make demo` runs).

Starts the recorder, the DAQ (sim), the wingbeat motor (sim), the tunnel (sim), the live
analysis and the sweep node as separate processes under a supervisor, runs the demo plan
through the /sweep/run action with a progress display, stops everything safely (sweep,
motors, DAQ, analysis, recorder last), then reduces the bag with flap-analyze and prints
the pitch-stability slope vs Strouhal number next to the QSBE predictions.

    flap-demo [--plan PLAN.yaml] [--out DIR] [--timeout S] [--namespace /rig1]

Results go to DIR (default results/demo-<UTC time>/): bag/ (rosbag2, mcap), the CSVs,
figures and summary.md of flap-analyze, the sweep journal, and logs/<node>.log.
Ctrl+C stops the rig safely and leaves no process behind. Exit code 0 on success,
1 when a node failed or the sweep did not complete, 2 for bad usage, 130 on Ctrl+C.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path
from typing import Mapping, Optional, Sequence
from urllib.parse import quote

from flap_common.domain import claim_domain

from flap_sweep.progress_display import ProgressDisplay, format_eta
from flap_sweep.sim_graph import normalise_namespace, ros_namespace_args, sim_rig
from flap_sweep.supervisor import (Interrupted, ProcessDied, ProcessSpec, StartupError,
                                   Supervisor)

SRC_PLANS = Path(__file__).resolve().parents[2] / 'plans'
PER_DEG = math.pi / 180.0


def ros_executable(package: str, name: str) -> str:
    """Path of ``package``'s executable ``name`` (what ``ros2 run package name`` runs)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = Path(prefix) / 'lib' / package / name if prefix else None
        if path is not None and path.exists():
            return str(path)
    raise FileNotFoundError(f'{package} {name} is not installed: run `make setup` and '
                            'source tools/env.sh (or install/setup.bash)')


def ros_args(params: Mapping[str, object], namespace: str = '') -> list[str]:
    args: list[str] = ros_namespace_args(namespace)
    for key, value in params.items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        args += ['-p', f'{key}:={value}']
    return ['--ros-args', *args] if args else []


def default_plan() -> Path:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share/flap_sweep/plans/demo.yaml').exists():
            return Path(prefix) / 'share/flap_sweep/plans/demo.yaml'
    return SRC_PLANS / 'demo.yaml'


def graph(out: Path, node_params: Optional[Mapping[str, Mapping[str, object]]] = None,
          namespace: str = '') -> list[ProcessSpec]:
    """The sim graph (``flap_sweep.sim_graph``) as supervised processes, with extra parameters,
    every node in ``namespace`` ('' = the root)."""
    extra = node_params or {}
    return [ProcessSpec(n.name, [ros_executable(n.package, n.executable),
                                 *ros_args({**n.params, **extra.get(n.name, {})}, n.namespace)],
                        ready_pattern=n.ready_pattern, ready_timeout_s=90.0,
                        stop_group=n.stop_group, stop_timeout_s=n.stop_timeout_s)
            for n in sim_rig(out, namespace)]


def foxglove_port(preferred: int = 8765) -> int:
    """``preferred`` when it is free on 127.0.0.1, else any free port (another demo has it)."""
    import socket
    for port in (preferred, 0):
        with socket.socket() as s:
            try:
                s.bind(('127.0.0.1', port))
            except OSError:
                continue
            return s.getsockname()[1]
    return preferred


def read_slopes(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline='', encoding='utf-8') as fh:
        return list(csv.DictReader(fh))


def _f(row: dict, key: str) -> float:
    try:
        return float(row.get(key, 'nan'))
    except ValueError:
        return math.nan


def slope_table(rows: Sequence[dict]) -> str:
    """The slope-vs-St table (per degree, as in the paper) with the QSBE predictions."""
    head = (f'{"body":<6} {"U m/s":>6} {"f Hz":>5} {"St":>6} {"n":>3} '
            f'{"dCm/da [1/deg]":>20} {"QSBE full":>10} {"QSBE red.":>10} {"x_ac/c":>7}')
    lines = [head, '-' * len(head)]
    for r in sorted(rows, key=lambda r: (r.get('body_config', ''), _f(r, 'strouhal'))):
        slope, se = _f(r, 'slope_per_deg'), _f(r, 'slope_se_per_deg')
        lines.append(f'{r.get("body_config", ""):<6} {_f(r, "wind_speed_mps"):>6.2f} '
                     f'{_f(r, "frequency_hz"):>5.2f} {_f(r, "strouhal"):>6.3f} '
                     f'{r.get("n_angles", ""):>3} {slope:>+10.5f} ± {se:<7.5f} '
                     f'{_f(r, "qsbe_full_per_deg"):>+10.5f} {_f(r, "qsbe_reduced_per_deg"):>+10.5f} '
                     f'{_f(r, "x_ac_chord"):>7.3f}')
    return '\n'.join(lines)


def stiffness_trend(rows: Sequence[dict]) -> Optional[float]:
    """Kendall-style rank agreement in [-1, 1] between St and pitch stiffness -dCm/da."""
    pts = [(_f(r, 'strouhal'), -_f(r, 'slope_per_deg')) for r in rows]
    pts = [p for p in pts if all(math.isfinite(v) for v in p)]
    # sets at the same St (within 0.005, e.g. U 3 m/s f 3 Hz vs U 5 m/s f 5 Hz) are ties
    pairs = [(a, b) for i, a in enumerate(pts) for b in pts[i + 1:] if abs(a[0] - b[0]) > 0.005]
    if not pairs:
        return None
    agree = sum(1 if (b[0] - a[0]) * (b[1] - a[1]) > 0 else -1 for a, b in pairs)
    return agree / len(pairs)


def isolate_graph() -> str:
    """Keep the demo's simulated graph to this machine and, unless ROS_DOMAIN_ID is set, on a
    domain no other flap demo on the machine uses (an flock held until exit). Returns the domain."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if 'ROS_DOMAIN_ID' in os.environ:
        return os.environ['ROS_DOMAIN_ID']
    domain = claim_domain(1, 29, start=0)   # the tests use 30..99
    os.environ['ROS_DOMAIN_ID'] = str(domain if domain is not None else 0)
    return os.environ['ROS_DOMAIN_ID']


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flap-demo', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--plan', help='sweep plan YAML (default: flap_sweep plans/demo.yaml)')
    p.add_argument('--out', help='results folder (default: results/demo-<UTC time>)')
    p.add_argument('--timeout', type=float, default=0.0,
                   help='give up on the sweep after this many seconds (default: 3x the plan estimate + 60 s)')
    p.add_argument('--param', action='append', default=[], metavar='NODE.NAME=VALUE',
                   help='extra node parameter, e.g. tunnel.sim.tau_s=0.5 (repeatable)')
    p.add_argument('--no-analysis', action='store_true', help='skip the offline analysis')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='run the whole graph in this ROS namespace, e.g. /rig1 (two rigs on one domain)')
    return p


def _node_params(items: Sequence[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        node, dot, name = key.partition('.')
        if not (sep and dot and name):
            raise ValueError(f'--param {item!r}: write NODE.NAME=VALUE, e.g. tunnel.sim.tau_s=0.5')
        out.setdefault(node, {})[name] = value
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    say = lambda text='': print(text, flush=True)  # noqa: E731
    from flap_sweep.plan import PlanError, load_plan
    from flap_sweep.trials import estimate_duration_s, expand

    plan_path = Path(args.plan) if args.plan else default_plan()
    try:
        plan = load_plan(str(plan_path))
        trials = expand(plan)
        node_params = _node_params(args.param)
        specs_ns = normalise_namespace(args.namespace)
        node_params.setdefault('foxglove', {}).setdefault('port', str(foxglove_port()))
    except (PlanError, OSError, ValueError) as exc:
        print(f'flap-demo: error: {exc}', file=sys.stderr)
        return 2
    estimate = estimate_duration_s(plan, trials)
    stamp = time.strftime('%Y%m%d-%H%M%S', time.gmtime())
    out = Path(args.out) if args.out else Path('results') / f'demo-{stamp}'
    if out.exists() and any(out.iterdir()):
        print(f'flap-demo: error: {out} exists and is not empty; give another --out', file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    timeout = args.timeout or 3 * estimate + 60
    try:
        specs = graph(out, node_params, args.namespace)
    except FileNotFoundError as exc:
        print(f'flap-demo: error: {exc}', file=sys.stderr)
        return 2

    say(f'flap demo: plan {plan.name!r} ({plan_path}): {len(trials)} trials, '
        f'estimated {format_eta(estimate)}')
    say(f'results folder: {out}/  (node logs in {out}/logs/)')
    domain = isolate_graph()
    say(f'ROS graph: domain {domain}, {os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"].lower()} discovery')
    say(f'watch it live from another shell: source tools/env.sh && ROS_DOMAIN_ID={domain} '
        f'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST flap-monitor --results {out}/monitor'
        + (f' --namespace {specs_ns}' if specs_ns else ''))
    ws_url = f'ws://127.0.0.1:{node_params["foxglove"]["port"]}'
    say(f'or in Foxglove: open {ws_url} (https://app.foxglove.dev?ds=foxglove-websocket&ds.url='
        f'{quote(ws_url, safe="")}) with the layout src/flap_analysis/foxglove/flap_rig.json')
    sup = Supervisor(out / 'logs')
    display = ProgressDisplay()
    session = None
    code = 0
    result = None
    t_start = time.monotonic()
    try:
        with sup.signals_raise():
            say('starting the nodes:')
            # together: the nodes need none of the others to come up (the launch file starts
            # them at once too), and their imports overlap on the cores; the sweep begins once
            # every one is ready
            sup.start_all(specs, on_ready=lambda name, took: say(
                f'  {name:<9} up ({took:.1f} s, pid {sup.get(name).proc.pid})'), together=True)
            from flap_sweep.ros.demo_session import SweepSession
            session = SweepSession(str(plan_path.resolve()), f'demo-{stamp}', display.feedback,
                                   display.result, timeout_s=timeout, namespace=specs_ns).start()
            say('running the sweep (Ctrl+C stops the rig safely):')
            while not session.done.wait(0.25):
                sup.check()
            display.finish()
            if session.error is not None:
                raise session.error
            result = session.result
            say(f'sweep {"complete" if result.success else "FAILED"}: {result.message} '
                f'({result.n_completed}/{result.n_trials} trials, {result.n_failed} failed, '
                f'in {format_eta(time.monotonic() - t_start)})')
            if not result.success:
                code = 1
            time.sleep(1.0)     # let the last results and events reach the recorder
            say('stopping the nodes (sweep, motors, DAQ, analysis, recorder) ...')
    except Interrupted as exc:
        display.finish()
        say(f'\n{exc}: stopping the rig safely ...')
        code = 130
    except StartupError as exc:
        display.finish()
        print(f'flap-demo: error: node {exc.name} failed to start: {exc.reason}\n'
              f'  log: {exc.log_path}\n--- last lines of {exc.name} ---\n{exc.log_tail}',
              file=sys.stderr, flush=True)
        code = 1
    except ProcessDied as exc:
        display.finish()
        print(f'flap-demo: error: {exc}', file=sys.stderr, flush=True)
        code = 1
    except (TimeoutError, RuntimeError) as exc:
        display.finish()
        print(f'flap-demo: error: {exc}', file=sys.stderr, flush=True)
        code = 1
    finally:
        if session is not None:
            session.close()
        outcomes = sup.stop_all()
    say('nodes stopped: ' + ', '.join(f'{n} {o}' for n, o in outcomes.items()))
    left = sup.running()
    if left:
        print(f'flap-demo: error: still running: {left}', file=sys.stderr)
        code = code or 1
    bag = out / 'bag'
    if (bag / '.writing').exists():
        from flap_bag.segments import recover
        from flap_bag.typestore import flap_typestore
        got = recover(bag, flap_typestore())
        say(f'recovered {len(got)} unfinished bag segment(s) of {bag}')
    if code == 130 or args.no_analysis or not (bag / 'metadata.yaml').exists():
        if (bag / 'metadata.yaml').exists():
            say(f'bag: {bag}  (analyse it with: flap-analyze {bag} --out {out})')
        return code
    try:
        return analyze(bag, out, code, say)
    except KeyboardInterrupt:
        print(f'\ninterrupted during the analysis; the bag is complete: {bag}', file=sys.stderr)
        return 130


def analyze(bag: Path, out: Path, code: int, say) -> int:
    say(f'\nanalysing {bag} with flap-analyze ...')
    from flap_analysis.cli.analyze import main as analyze_main
    rc = analyze_main([str(bag), '--out', str(out)])
    rows = read_slopes(out / 'slopes.csv')
    rows = [r for r in rows if r.get('body_subtracted') == 'true'] or rows   # slopes.csv also has the raw rows
    if rows:
        say('\npitch stability slope vs Strouhal number (slopes per degree; QSBE = quasi-steady '
            'blade-element prediction):')
        say(slope_table(rows))
        trend = stiffness_trend([r for r in rows if r.get('body_config') == rows[0].get('body_config')])
        if trend is not None:
            verdict = 'grows' if trend > 0 else 'does not grow'
            say(f'pitch stiffness -dCm/da {verdict} with St (rank agreement {trend:+.2f}; '
                'the paper: flapping amplifies pitch stability)')
    else:
        say('no stability slopes could be fitted (see problems.txt)')
    figures = sorted(p.name for p in out.glob('*.png'))
    say(f'\nresults in {out}/: bag/ (rosbag2, mcap), trials.csv, slopes.csv, summary.md'
        + (f', figures: {", ".join(figures)}' if figures else ''))
    return code or (0 if rc == 0 else 1)


if __name__ == '__main__':
    sys.exit(main())
