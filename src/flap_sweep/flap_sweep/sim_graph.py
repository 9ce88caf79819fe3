"""The simulated rig's node graph, defined once: `make demo` (flap-demo) supervises it and
``launch/sim_rig.launch.py`` launches it on a full ROS 2 install.

Each entry names the node's package and executable, its parameters (the sim rig as the demo
plan's ``estimate`` section assumes it), the log line that says it is ready (for the managed
hardware nodes: the line they log once active, autostart), and its stop
group: the sweep stops first (0), then the actuators ramp down (1), the DAQ (2), the analysis
and the Foxglove view (3) and the recorder last (4), so nothing that is still measuring loses its recorder.
With a ``namespace`` (e.g. '/rig1') every node runs in it, so two rigs share a ROS domain.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from flap_common.namespace import normalise_namespace


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph."""

    name: str
    package: str
    executable: str
    params: dict = field(default_factory=dict)
    ready_pattern: str = ''
    stop_group: int = 0
    stop_timeout_s: float = 15.0
    namespace: str = ''          # '' = the root


def ros_namespace_args(namespace: str) -> list[str]:
    """The ROS arguments that put a node in ``namespace`` (none for the root)."""
    ns = normalise_namespace(namespace)
    return ['-r', f'__ns:={ns}'] if ns else []


def sim_rig(out: Path, namespace: str = '') -> list[GraphNode]:
    """The sim graph in start order; ``out`` is the results folder (bag, journal);
    ``namespace`` the ROS namespace of every node ('' = the root)."""
    ns = normalise_namespace(namespace)
    return [replace(n, namespace=ns) for n in _sim_rig(out)]


def _sim_rig(out: Path) -> list[GraphNode]:
    return [
        GraphNode('recorder', 'flap_sweep', 'recorder_node', {'bag_path': str(out / 'bag')},
                  r'recording \d+ topics', 4),
        GraphNode('daq', 'flap_daq', 'daq_node', {'backend': 'sim'}, r'backend streaming', 2),
        # 5 Hz/s wingbeat ramps and a 20 deg/s pitch arm (the defaults are the cautious values
        # of the real robot)
        GraphNode('motor', 'flap_motor', 'motor_node',
                  {'backend': 'sim', 'acceleration_hzps': 5.0, 'pitch_rate_degps': 20.0,
                   'pitch_settle_s': 0.2}, r'motor_node ready \(active\)', 1, stop_timeout_s=25.0),
        # a small tunnel's fan: 0.5 s spin-up instead of the default 2 s keeps the demo short
        GraphNode('tunnel', 'flap_motor', 'tunnel_node', {'backend': 'sim', 'sim.tau_s': 0.5},
                  r'tunnel_node ready \(active\)', 1),
        # live analysis from the 10 Hz sample blocks: the same numbers for a fraction of the
        # CPU of a second 9 kHz subscriber (the recorder already takes every sample)
        GraphNode('analysis', 'flap_analysis', 'analysis_node', {'input': 'block'},
                  r'analysis_node: input', 3),
        GraphNode('sweep', 'flap_sweep', 'sweep_node', {'journal_dir': str(out), 'rig_mode': 'sim'},
                  r'sweep_node ready', 0, stop_timeout_s=20.0),
        # the Foxglove live view on ws://127.0.0.1:<port> (flap-demo picks a free port)
        GraphNode('foxglove', 'flap_analysis', 'foxglove_node', {'port': 8765},
                  r'serving \d+ channels', 3),
    ]
