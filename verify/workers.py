"""Worker process pools that an interrupt (Ctrl-C, ``kill``) shuts down cleanly.

Workers ignore SIGINT: a Ctrl-C in a terminal reaches the whole process group, and a
worker dying of ``KeyboardInterrupt`` prints its own traceback (one per worker and task).
The parent alone handles the interrupt and then :func:`shutdown_pool` terminates the
workers, so none is left running and nothing is printed twice.

A worker ignores SIGINT from its first instruction, not only once its initializer runs: the
pool starts workers (on ``submit``) with SIGINT *blocked* in the starting thread, and a
blocked signal stays blocked across ``fork``/``exec``. Otherwise a Ctrl-C during a worker's
start-up (its imports take about a second) printed a ``spawn_main`` traceback. The parent
loses nothing: a SIGINT arriving meanwhile is handled by another thread's C handler, or
stays pending until the mask is restored a few milliseconds later.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import signal
import threading

__all__ = ["process_pool", "shutdown_pool"]


def _ignore_interrupts() -> None:  # runs in each worker (top-level: picklable for spawn)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread for the ``with`` block (a process started meanwhile
    inherits the block); nothing where the platform has no signal masks."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class _InterruptProofPool(cf.ProcessPoolExecutor):
    """A process pool whose workers are started with SIGINT blocked (they spawn on ``submit``)."""

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        with _sigint_blocked():
            return super().submit(fn, *args, **kwargs)


def process_pool(workers: int | None) -> cf.ProcessPoolExecutor:
    """A ``spawn`` process pool whose workers ignore SIGINT from their start.

    spawn: each worker starts clean with the parent's current ``sys.path`` (forkserver
    would freeze ``sys.path`` when its server first starts; fork is unsafe with threads).
    """
    return _InterruptProofPool(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_ignore_interrupts)


def shutdown_pool(pool: cf.ProcessPoolExecutor, *, interrupted: bool) -> None:
    """Shut ``pool`` down: wait for running tasks normally; on an interrupt terminate the
    workers at once (their results are not wanted) and reap them."""
    if not interrupted:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    # a second Ctrl-C / kill while the workers are stopped must not cut the cleanup short
    held = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):  # not the main thread
            held[sig] = signal.signal(sig, signal.SIG_IGN)
    try:
        _terminate(pool)
    finally:
        for sig, handler in held.items():
            signal.signal(sig, handler)


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    # the executor's manager thread may trip over the workers terminated under it (a broken
    # pipe, a closed handle) and print a thread traceback: the process is stopping anyway
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        _silence_thread(manager)
    # _processes: the executor has no public way to stop running tasks (Python 3.11-3.13)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    with contextlib.suppress(Exception):
        pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
    if manager is not None:
        with contextlib.suppress(Exception):
            manager.join(timeout=5)


_SILENCED: set[int] = set()


def _silence_thread(thread: threading.Thread) -> None:
    """Drop an uncaught exception of ``thread`` instead of printing its traceback."""
    _SILENCED.add(id(thread))
    previous = threading.excepthook
    if getattr(previous, "_cbfcert_filter", False):
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        if args.thread is not None and id(args.thread) in _SILENCED:
            return
        previous(args)

    hook._cbfcert_filter = True  # type: ignore[attr-defined]
    threading.excepthook = hook
