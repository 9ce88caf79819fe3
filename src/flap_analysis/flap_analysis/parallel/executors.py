"""The executors that run the units: here one after another, local worker processes, or a
Dask cluster; the same calls, the same results, in any order."""
from __future__ import annotations

import multiprocessing as mp
import queue as queue_mod
import uuid
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Optional

from .units import Call, Then, UnitResult, _init_worker, reduce_segments, reduce_unit


def _keep_freed_memory() -> None:
    """glibc: keep freed blocks of up to 32 MB in the heap instead of unmapping them.

    Every chunk read allocates a few hundred kB to a few MB (the chunk, the decoded samples)
    and frees them soon after; by default glibc maps and unmaps such blocks, and touching the
    fresh pages cost about 500,000 page faults and a fifth of the CPU per 20 M samples. The
    heap then stays at the reading's peak (one segment), which is the bound anyway. Set in
    this process before the workers fork, so they inherit it; a no-op elsewhere.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024)
    mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024)


_MALLOC_TUNED = False


# ----- executors ----------------------------------------------------------------------------
def _start_hook(ex: Any) -> None:
    hook, ex.started = getattr(ex, 'started', None), None
    if hook is not None:
        import threading
        threading.Thread(target=hook, name='flap-analyze-setup', daemon=True).start()


class _Serial:
    """Runs the calls here, one after another (``--jobs 1``)."""

    width = 1

    def __init__(self, count: Callable[[Any, int], None]) -> None:
        self.count = count

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        out = {}
        todo = deque(calls)
        while todo:
            key, fn, args, kw = todo.popleft()
            takes_report = fn is reduce_unit or fn is reduce_segments
            out[key] = fn(*args, **kw, report=self.count) if takes_report else fn(*args, **kw)
            if then is not None:
                todo += then(key, out[key])
        return out

    def close(self) -> None:
        pass


class _Pool:
    """Local worker processes; progress comes back through a queue."""

    def __init__(self, jobs: int, count: Callable[[Any, int], None]) -> None:
        # fork: workers start at once with the modules loaded, and are this process's own
        # children (their CPU shows in its rusage); spawn where there is no fork
        ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
        self.q = ctx.Queue()
        self.count = count
        self.width = jobs
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                                        initargs=(self.q,))

    def _drain(self, timeout: Optional[float]) -> None:
        try:
            while True:
                item = self.q.get(timeout=timeout) if timeout else self.q.get_nowait()
                if item is None:        # a call finished (see run): stop waiting at once
                    if timeout:
                        return
                    continue
                self.count(*item)
                timeout = None
        except queue_mod.Empty:
            pass

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        futures: dict = {}
        finished: queue_mod.SimpleQueue = queue_mod.SimpleQueue()

        # completions come by callback (polling every future after every progress message cost
        # O(units^2): about 1 s of the parent's CPU for a thousand segments), and each wakes
        # the wait below at once instead of after its timeout
        def one_done(key: Any) -> None:
            finished.put(key)
            self.q.put(None)

        def submit(batch: list) -> None:
            for key, fn, args, kw in batch:
                futures[key] = f = self.pool.submit(fn, *args, **kw)
                f.add_done_callback(lambda _f, key=key: one_done(key))
        submit(calls)
        if futures:                 # a fork pool has started all its workers at the first submit
            _start_hook(self)
        n_done = 0
        while n_done < len(futures):
            self._drain(0.2)
            while True:
                try:
                    key = finished.get_nowait()
                except queue_mod.Empty:
                    break
                n_done += 1
                if then is not None:
                    submit(then(key, futures[key].result()))
        out = {key: f.result() for key, f in futures.items()}
        self._drain(None)
        return out

    def close(self) -> None:
        self.pool.shutdown()
        self._drain(None)
        self.q.close()


SCHEDULER_CONNECT_TIMEOUT_S = 10.0    # how long --scheduler tries to reach the cluster


class _Dask:
    """A Dask distributed cluster; a unit's messages count when it finishes."""

    def __init__(self, scheduler: str, count: Callable[[Any, int], None]) -> None:
        try:
            from distributed import Client
        except ImportError as exc:     # pragma: no cover - distributed is pinned in requirements.txt
            raise RuntimeError('--scheduler needs dask.distributed (pip install -r requirements.txt)') from exc
        try:
            self.client = Client(scheduler, timeout=SCHEDULER_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise RuntimeError(f'cannot reach the Dask scheduler {scheduler}: {exc} (is the cluster up, '
                               'and is the address tcp://HOST:PORT?)') from exc
        self.count = count
        try:
            self.width = max(1, len(self.client.scheduler_info().get('workers', {})))
        except Exception:  # noqa: BLE001 - only sizes the batches
            self.width = 8
        self.tag = uuid.uuid4().hex[:12]      # keys of this call only, never an earlier call's

    def run(self, calls: list[Call], then: Optional[Then] = None) -> dict:
        from distributed import as_completed
        _start_hook(self)
        by_key: dict = {}

        def submit(batch: list) -> list:
            futs = []
            for key, fn, args, kw in batch:
                fut = self.client.submit(fn, *args, **kw, pure=False,
                                         key=f'flap-{fn.__name__}-{"-".join(map(str, key))}-{self.tag}')
                by_key[fut.key] = key
                futs.append(fut)
            return futs
        out = {}
        pending = as_completed(submit(calls))
        for fut in pending:
            res = fut.result()
            key = by_key[fut.key]
            out[key] = res
            for r in (res if isinstance(res, list) else [res]):
                if isinstance(r, UnitResult):
                    self.count(r.index, r.n_messages)
            if then is not None:
                for more in submit(then(key, res)):
                    pending.add(more)
        return out

    def close(self) -> None:
        self.client.close()


