"""The ROS namespace of a flap CLI that is itself a node (flap-sweep, flap-monitor, flap-demo).

Every such CLI takes the standard ``--ros-args -r __ns:=/rig1`` and, for convenience,
``--namespace /rig1`` (the same remap); names then resolve in that rig's namespace.

    parser = argparse.ArgumentParser(...); add_namespace_option(parser)
    args, ros_args = parse_with_ros_args(parser, argv)     # ros_args: for rclpy.init(args=...)
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from flap_common.namespace import normalise_namespace

__all__ = ['add_namespace_option', 'normalise_namespace', 'namespace_ros_args', 'parse_with_ros_args']


def add_namespace_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--namespace', default='', metavar='NS',
                        help='ROS namespace of the rig, e.g. /rig1 (the same as '
                             '--ros-args -r __ns:=/rig1); default: the root')


def namespace_ros_args(namespace: str) -> list[str]:
    """The ``--ros-args -r __ns:=NS`` that puts a node in ``namespace`` ([] for the root)."""
    ns = normalise_namespace(namespace)
    return ['--ros-args', '-r', f'__ns:={ns}'] if ns else []


def parse_with_ros_args(parser: argparse.ArgumentParser, argv: Optional[Sequence[str]] = None
                        ) -> tuple[argparse.Namespace, list[str]]:
    """Parse ``argv`` (default sys.argv[1:]) without its ROS arguments; return the options and
    the argument list for ``rclpy.init(args=...)``: the given ROS arguments plus --namespace.
    A bad --namespace is a usage error (exit 2)."""
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(remove_ros_args([parser.prog, *argv])[1:])
    try:
        extra = namespace_ros_args(getattr(args, 'namespace', '') or '')
    except ValueError as exc:
        parser.error(str(exc))
    return args, [parser.prog, *argv, *extra]
