"""Power-loss safe file steps: a file's data, then its rename, then its directory, on disk.

A rename is durable only once the directory that holds the new name is fsync'ed; a renamed
file's data only if the file was fsync'ed before the rename. Every "done" the recorder reports
(a confirmed trial, a recovered segment) comes after these three steps, in this order.
"""
from __future__ import annotations

import os
from pathlib import Path


def fsync_file(path: os.PathLike | str) -> None:
    """Put the data of the file at ``path`` on disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: os.PathLike | str) -> None:
    """Put the entries of directory ``path`` (new names, removed names) on disk."""
    fd = os.open(path, os.O_RDONLY | getattr(os, 'O_DIRECTORY', 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_durably(src: os.PathLike | str, dst: os.PathLike | str, fsync: bool = True) -> None:
    """Move ``src`` to ``dst`` so that after a power cut ``dst`` holds all of ``src``'s data
    (file fsync, rename, directory fsync). ``fsync=False``: the rename only."""
    if fsync:
        fsync_file(src)
    os.replace(src, dst)
    if fsync:
        fsync_dir(Path(dst).parent)
