"""Nanosecond time helpers (stamps travel as int ns inside the cores)."""
from __future__ import annotations

NS_PER_S = 1_000_000_000
NS = NS_PER_S          # the short name the cores use


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> int ns."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_sec_nanosec(t_ns: int) -> tuple[int, int]:
    t_ns = int(t_ns)
    return t_ns // NS_PER_S, t_ns % NS_PER_S
