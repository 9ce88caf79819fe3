"""Which /recorder/trials confirmations the sweep believes (issue 24).

A trial is journaled verified on the recorder's word; anyone on the network can publish on
/recorder/trials. The sweep takes confirmations only from the recorder it identified: the one
writer on the topic, belonging to the expected recorder node (``recorder_node`` in the sweep's
namespace). With a second writer on the topic a confirmation cannot be told from a forgery, so
none is taken (the trial is redone, or the sweep stops, rather than a trial journaled that no
bag holds); each refusal is counted and reported. A recorder that restarts (a new writer of
the same node, the old one gone) is identified again. DDS cannot tie a message to its writer
in rclpy; the writers on the topic are what the graph shows. Only SROS2 (a full ROS install)
keeps a stranger from joining the graph at all: docs/network-security.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence


class ForgedConfirmation(ValueError):
    """A /recorder/trials message the sweep does not believe."""


@dataclass
class RecorderIdentity:
    expected_node: str                 # fully qualified node name, e.g. '/recorder_node'
    gid: Optional[str] = None          # the identified recorder's writer
    refused: int = 0

    def check(self, writers: Sequence[tuple[str, str]]) -> tuple[bool, str]:
        """``writers``: (node's full name, writer gid) of every publisher on /recorder/trials
        now. Returns (believe the confirmation, what to log: '' when nothing new)."""
        names = sorted(node for node, _ in writers)
        if len(writers) != 1:
            self.refused += 1
            return False, (f'{len(writers)} publishers on /recorder/trials ({", ".join(names) or "none"}): '
                           f'a confirmation cannot be told from a forgery, ignored; only '
                           f'{self.expected_node} may publish there')
        node, gid = writers[0]
        if node != self.expected_node:
            self.refused += 1
            return False, (f'a confirmation from {node} was ignored: only {self.expected_node} '
                           'confirms trials')
        if gid != self.gid:
            first, self.gid = self.gid is None, gid
            return True, (f'recorder identified: {node}' if first else
                          f'recorder {node} restarted (new writer): identified again')
        return True, ''
