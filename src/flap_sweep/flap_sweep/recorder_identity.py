"""Which /recorder/trials confirmations the sweep believes (issue 24).

A trial is journaled verified on the recorder's word; anyone on the network can publish on
/recorder/trials. The sweep takes confirmations only from the recorder it identified: the one
writer on the topic, belonging to the expected recorder node (``recorder_node`` in the sweep's
namespace). With a second writer on the topic a confirmation cannot be told from a forgery, so
none is taken (the trial is redone, or the sweep stops, rather than a trial journaled that no
bag holds); each refusal is counted and reported. A recorder that restarts (a new writer of
the same node, the old one gone) is identified again.

A recorder killed and restarted leaves its dead writer on the graph until DDS drops it (the
participant's lease, ~20 s with Fast DDS): meanwhile the topic has two writers of the expected
node, one of them the identified one. The restarted recorder's confirmations are then *held*,
not believed: once the graph shows only a new writer of the expected node (the identified one
left) they are believed; if instead the other writer leaves (the identified recorder stayed: it
was not a restart) they are refused. DDS cannot tie a message to its writer
in rclpy; the writers on the topic are what the graph shows. Only SROS2 (a full ROS install)
keeps a stranger from joining the graph at all: docs/network-security.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

Writers = Sequence[tuple[str, str]]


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

    def restart_in_progress(self, writers: Writers) -> bool:
        """Two or more writers, all of the expected node, the identified one among them: the
        identified recorder restarted and DDS has not yet dropped its dead writer."""
        return (self.gid is not None and len(writers) > 1
                and all(node == self.expected_node for node, _ in writers)
                and any(gid == self.gid for _, gid in writers))

    def settle(self, writers: Writers) -> Optional[bool]:
        """For confirmations held while a restart was in progress: True = believe them (only a
        new writer of the expected node is left; it becomes the identified one), False = refuse
        them (the identified writer stayed, the other left, or a stranger is alone), None = the
        graph has not settled yet."""
        if len(writers) != 1:
            return None if self.restart_in_progress(writers) else False
        node, gid = writers[0]
        if node != self.expected_node or gid == self.gid:
            return False
        self.gid = gid
        return True
