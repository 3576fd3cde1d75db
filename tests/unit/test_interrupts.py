"""The interrupt guard (verify/interrupts.py): an interrupt Python drops is delivered again, a
second one exits 130 at once. Each case runs in its own interpreter (signals, handlers)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

# a gc callback in which SIGINT arrives: the handler runs inside the callback, so Python drops
# its KeyboardInterrupt ("Exception ignored in ...") -- what Hypothesis's GC timing did to stress
_DROP_IN_GC = """
import gc, signal, sys, time
fired = []
def callback(phase, info):
    if phase == "start" and not fired:
        fired.append(1)
        signal.raise_signal(signal.SIGINT)
        for _ in range(100):  # bytecodes: the Python handler runs here, inside the callback
            pass
gc.callbacks.append(callback)
"""

_BUSY = """
t0 = time.monotonic()
try:
    GUARD
        gc.collect()
        while time.monotonic() - t0 < 8:  # busy: an interrupt that is not lost ends this early
            pass
    print("ran on", flush=True)
except KeyboardInterrupt:
    print(f"interrupted after {time.monotonic() - t0:.3f} s", flush=True)
"""


def _run(code: str, *, timeout: float = 60, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True,
                          text=True, timeout=timeout,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw)


def _seconds(out: str) -> float:
    assert out.startswith("interrupted after"), out
    return float(out.split()[2])


def test_without_the_guard_python_drops_an_interrupt_in_a_gc_callback() -> None:
    # the defect the guard exists for (so the next test shows the guard, not luck)
    p = _run(_DROP_IN_GC + _BUSY.replace("GUARD", "if True:"))
    assert p.stdout.strip() == "ran on", p
    assert "Exception ignored" in p.stderr and "KeyboardInterrupt" in p.stderr


def test_an_interrupt_dropped_in_a_gc_callback_is_delivered_again_at_once() -> None:
    code = ("from verify.interrupts import interrupt_guard\n" + _DROP_IN_GC
            + _BUSY.replace("GUARD", "with interrupt_guard() as state:"))
    p = _run(code)
    # well before the 2 s watchdog: the unraisable hook delivered it again
    assert _seconds(p.stdout) < 1.5, p
    assert "Exception ignored" not in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_an_interrupt_swallowed_by_a_bare_except_is_delivered_again_by_the_watchdog() -> None:
    code = """
    import signal, time
    from verify.interrupts import interrupt_guard
    t0 = time.monotonic()
    try:
        with interrupt_guard() as state:
            try:
                signal.raise_signal(signal.SIGINT)
                for _ in range(100):
                    pass
            except:  # noqa: E722 -- a library that swallows everything
                pass
            while time.monotonic() - t0 < 20:
                pass
        print("ran on", flush=True)
    except KeyboardInterrupt:
        print(f"interrupted after {time.monotonic() - t0:.3f} s redelivered {state.redelivered}", flush=True)
    """
    p = _run(code)
    assert 1.5 < _seconds(p.stdout) < 10, p
    assert p.stdout.split()[-1] == "1", p


def test_a_second_interrupt_exits_130_at_once_and_stops_worker_processes(tmp_path: Path) -> None:
    pid_file = tmp_path / "worker.pid"
    code = f"""
    import multiprocessing, time
    from pathlib import Path
    from verify.interrupts import interrupt_guard
    if __name__ == "__main__":
        with interrupt_guard():
            w = multiprocessing.get_context("spawn").Process(target=time.sleep, args=(120,))
            w.start()
            Path({str(pid_file)!r}).write_text(str(w.pid))
            while True:  # a command stuck in a cleanup that swallows every interrupt
                try:
                    while True:
                        time.sleep(0.01)
                except KeyboardInterrupt:
                    pass
    """
    script = tmp_path / "stuck.py"
    script.write_text(textwrap.dedent(code))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, str(script)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        worker = int(pid_file.read_text())
        p.send_signal(signal.SIGINT)
        time.sleep(0.5)
        assert p.poll() is None  # the first is swallowed (and delivered again, swallowed again)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=10)
        assert time.monotonic() - t0 < 5
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, err
    assert err.strip() == "interrupted again: stopped at once", err
    deadline = time.monotonic() + 5
    while _running(worker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _running(worker), "the worker process was left running"


def _running(pid: int) -> bool:
    """``pid`` exists and is not a zombie (a killed worker waits to be reaped by init)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
    return state != "Z"


def test_an_ignored_sigint_stays_ignored() -> None:
    # a job a non-interactive shell starts in the background ignores SIGINT; the guard keeps that
    code = """
    import signal, time
    from verify.interrupts import interrupt_guard
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with interrupt_guard():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        signal.raise_signal(signal.SIGINT)
        time.sleep(0.2)
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    print("ignored")
    """
    p = _run(code)
    assert p.stdout.strip() == "ignored", p


def test_sigterm_raises_interrupted_and_the_handlers_are_restored() -> None:
    code = """
    import signal, sys
    from verify.exit_codes import Interrupted
    from verify.interrupts import interrupt_guard
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM), sys.unraisablehook
    try:
        with interrupt_guard():
            signal.raise_signal(signal.SIGTERM)
            for _ in range(1000):
                pass
    except Interrupted as exc:
        print(exc.line())
    after = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM), sys.unraisablehook
    print(before == after)
    """
    p = _run(code)
    assert p.stdout.split("\n")[:2] == ["terminated (SIGTERM)", "True"], p


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks")
def test_pool_workers_are_born_with_sigint_blocked() -> None:
    # blocked from the first instruction (inherited), not only ignored once the initializer ran:
    # a Ctrl-C during a worker's start-up must not print a spawn_main traceback
    from verify.workers import process_pool, shutdown_pool

    pool = process_pool(1)
    try:
        blocked = pool.submit(signal.pthread_sigmask, signal.SIG_BLOCK, []).result(timeout=120)
        handler = pool.submit(signal.getsignal, signal.SIGINT).result(timeout=120)
    finally:
        shutdown_pool(pool, interrupted=False)
    assert signal.SIGINT in blocked
    assert handler == signal.SIG_IGN
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # the parent: unchanged


def test_an_interrupt_caught_after_an_exec_of_a_string_still_exits_130(tmp_path: Path) -> None:
    # CPython marks it "unhandled" when it leaves exec(str) (dataclasses build methods so) and
    # `python -m` then kills itself by SIGINT at exit, whatever sys.exit said
    (tmp_path / "interrupted_in_exec.py").write_text(textwrap.dedent("""
        import sys
        from verify.interrupts import forget_caught_interrupt
        try:
            exec("raise KeyboardInterrupt")
        except KeyboardInterrupt:
            if sys.argv[1:] == ["forget"]:
                forget_caught_interrupt()
        sys.exit(130)
    """))
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{tmp_path}")
    codes = [subprocess.run([sys.executable, "-m", "interrupted_in_exec", *arg], env=env, cwd=tmp_path,
                            timeout=60).returncode for arg in ([], ["forget"])]
    assert codes == [-signal.SIGINT, 130]
