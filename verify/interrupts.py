"""Ctrl-C and SIGTERM that always stop a command, however busy it is.

Python delivers a signal by raising ``KeyboardInterrupt`` in the main thread at the next
bytecode boundary. When that boundary lies in a garbage-collector callback, a ``__del__``
method or a weakref finaliser, the interpreter *drops* the exception (it prints "Exception
ignored in ..." and calls :data:`sys.unraisablehook`) and the command runs on as if no
Ctrl-C had come. Hypothesis registers such a callback (``gc.callbacks``, its GC timing), and
``cbfcert stress`` allocates enough to collect every few milliseconds: about one Ctrl-C in
ten was lost that way and a 100000-trial search ran on for minutes.

:func:`interrupt_guard` (entered by :func:`verify.cli.main` around every command) installs:

* SIGINT and SIGTERM handlers: the first raises ``KeyboardInterrupt`` (SIGTERM:
  :class:`~verify.exit_codes.Interrupted`) as Python does, so ``finally`` blocks run, partial
  results are kept and worker pools are stopped (:func:`verify.workers.shutdown_pool`);
* a :data:`sys.unraisablehook` that sees a dropped interrupt and delivers it again: a helper
  thread calls :func:`_thread.interrupt_main`, which runs the handler once more in the main
  thread at its next boundary, outside the callback, where the exception propagates (if that
  boundary is in a callback again, the hook sees it again). Nothing is printed for it;
* a watchdog thread: while the command still runs 2 s after the signal (an interrupt
  dropped where no hook sees it, e.g. a bare ``except:`` in a library), it delivers the
  interrupt again, every 2 s;
* a second signal while the first is unwinding (something is stuck: the user presses Ctrl-C
  again) kills the worker processes and exits 130 at once with :func:`os._exit`. Files are
  written atomically (:mod:`controllers.files`), so each is complete or absent; a sweep's
  ``--resume`` file holds whole lines.

Before the guard, while the program loads the CLI (~0.15 s: click, the command modules),
:func:`exit_while_loading` makes a Ctrl-C print ``interrupted`` and exit 130 at once: there
is nothing to clean up yet, and Python's default would print an import traceback.
"""

from __future__ import annotations

import _thread
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

from .exit_codes import ExitCode, Interrupted

__all__ = ["interrupt_guard", "InterruptState", "exit_while_loading", "loading_done", "forget_caught_interrupt"]


#: Wait before delivering a dropped interrupt again [s].
_REDELIVERY_DELAY = 0.02
#: While a command interrupted this long ago still runs, it is interrupted again [s].
_WATCHDOG_PERIOD = 2.0


class InterruptState:
    """What the guard of one command has seen. Mutable (not a frozen result): the signal
    handlers, the unraisable hook and the helper threads update it while the command runs.

    Attributes
    ----------
    signals : int
        Signals (SIGINT, SIGTERM) received from outside, not counting re-deliveries.
    redelivered : int
        Interrupts delivered again (dropped in a callback, or the watchdog's).
    active : bool
        The guard is installed (re-deliveries stop once it is not).
    last : int
        The last signal received (what a re-delivery repeats: SIGINT or SIGTERM).
    pending_redelivery : bool
        The next handler call is a re-delivery, not a new signal (it is not counted).
    lock : threading.Lock
        Orders a re-delivery against the guard's removal.
    """

    def __init__(self) -> None:
        self.signals = 0
        self.redelivered = 0
        self.active = True
        self.last = signal.SIGINT
        self.pending_redelivery = False
        self.lock = threading.Lock()


def _hard_exit(line: str) -> None:
    """Kill this process's worker processes and exit 130 now (no cleanup, no atexit)."""
    for child in multiprocessing.active_children():
        with contextlib.suppress(Exception):
            child.kill()
    with contextlib.suppress(Exception):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    os._exit(int(ExitCode.INTERRUPTED))


def _make_handler(state: InterruptState):
    def handler(signum, frame):  # noqa: ARG001
        if state.pending_redelivery:  # our own re-delivery of a dropped interrupt: not a new signal
            state.pending_redelivery = False
        else:
            state.signals += 1
            state.last = signum
            if state.signals >= 2:
                _hard_exit("interrupted again: stopped at once")
            threading.Thread(target=_watch, args=(state,), name="cbfcert-interrupt-watchdog",
                             daemon=True).start()
        if state.last == signal.SIGTERM:
            raise Interrupted("terminated (SIGTERM)")
        raise KeyboardInterrupt

    return handler


def _make_unraisable_hook(state: InterruptState, previous):
    def hook(unraisable) -> None:
        if not (state.active and isinstance(unraisable.exc_value, KeyboardInterrupt)):
            previous(unraisable)
            return
        # dropped in a gc callback / __del__: deliver it again from outside that frame
        threading.Thread(target=_redeliver, args=(state,), name="cbfcert-redeliver-interrupt",
                         daemon=True).start()

    return hook


def _redeliver(state: InterruptState) -> None:
    # wait until the main thread has left the hook (an exception raised in the hook itself
    # would be dropped for good) and, very likely, the collection that called it
    time.sleep(_REDELIVERY_DELAY)
    _interrupt_main(state)


def _watch(state: InterruptState) -> None:
    # the safety net for an interrupt dropped where no hook sees it (a bare ``except:`` in a
    # library, a C extension clearing the error): while the command still runs, interrupt it
    # again. A cleanup that must not be cut short ignores the signals meanwhile
    # (verify.workers.shutdown_pool); interrupt_main is a no-op then.
    while True:
        time.sleep(_WATCHDOG_PERIOD)
        if not _interrupt_main(state):
            return


def _interrupt_main(state: InterruptState) -> bool:
    """Run the handler of ``state.last`` again in the main thread; ``False`` once the guard is off."""
    with state.lock:
        if not state.active:
            return False
        state.redelivered += 1
        state.pending_redelivery = True
        _thread.interrupt_main(state.last)
        return True


@contextlib.contextmanager
def interrupt_guard() -> Iterator[InterruptState | None]:
    """Install the handlers and hook above for the ``with`` block; restore the previous ones
    after. Off the main thread (signals cannot be handled there) it does nothing and yields
    ``None``."""
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    state = InterruptState()
    handler = _make_handler(state)
    # SIGINT only where Python handles it: a job started in the background by a shell that
    # ignores SIGINT (`cbfcert ... &`) keeps ignoring it, as without the guard
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, handler)
    previous_term = signal.signal(signal.SIGTERM, handler)
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _make_unraisable_hook(state, previous_hook)
    try:
        yield state
    finally:
        with state.lock:
            state.active = False
        sys.unraisablehook = previous_hook
        signal.signal(signal.SIGTERM, previous_term)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)


def _exit_now(signum, frame):  # noqa: ARG001
    _hard_exit("interrupted" if signum == signal.SIGINT else "terminated (SIGTERM)")


def exit_while_loading(as_program: bool) -> tuple | None:
    """When ``as_program`` (this process is the ``cbfcert`` command, not a library import) and
    Python handles SIGINT: exit 130 at once on SIGINT or SIGTERM until :func:`loading_done`.
    Returns what :func:`loading_done` restores (``None``: nothing was changed)."""
    if not as_program or threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return None
    return (signal.signal(signal.SIGINT, _exit_now), signal.signal(signal.SIGTERM, _exit_now))


def loading_done(previous: tuple | None) -> None:
    """Restore the handlers :func:`exit_while_loading` replaced."""
    if previous is not None:
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])


def forget_caught_interrupt() -> None:
    """Let ``sys.exit(130)`` exit with 130 after an interrupt was caught.

    CPython (3.11) marks an interrupt "unhandled" when a ``KeyboardInterrupt`` leaves code run
    by ``exec`` of a *string* -- ``dataclasses`` and ``namedtuple`` build their methods that
    way, so an interrupt during an import often does -- even when an outer ``except`` then
    handles it; ``python -m`` then kills itself with SIGINT at exit (status -2, not 130). Each
    ``exec`` of a string clears the mark first; an empty one clears it and sets nothing.
    """
    exec("pass")  # noqa: S102 -- a constant string: clears the mark (see the docstring)
