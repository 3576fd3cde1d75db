"""Exit code 130 on Ctrl-C: the CLI turns an interrupt into a one-line message, no traceback,
promptly, with no process left running -- for every long command, at any moment."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PRESETS = ROOT / "controllers" / "presets"

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGINT semantics")

#: After SIGINT the command must be gone within this long [s] (it takes ~0.2 s on an idle
#: machine; the margin is for a loaded CI runner, a hang runs for minutes).
PROMPT = 120.0


def _group_cpu_seconds(pgid: int) -> float:
    """User + system CPU seconds of the processes of group ``pgid`` (the command and its
    workers; Linux ``/proc``; elsewhere 8 s of wall time)."""
    proc = Path("/proc")
    if not (proc / "self" / "stat").exists():
        time.sleep(8)
        return float("inf")
    total = 0.0
    for stat in proc.glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid:
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _running_in_group(pgid: int) -> list[str]:
    out = subprocess.run(["ps", "-o", "pid=,stat=", "-g", str(pgid)], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if line.split() and not line.split()[1].startswith("Z")]


def _interrupt(args: list[str], cwd: Path, *, after_cpu: float, to_group: bool,
               ready=lambda: True) -> tuple[int, str, float]:
    """Run ``cbfcert ARGS`` in its own process group, send SIGINT once the group has used
    ``after_cpu`` CPU seconds (CPU, not wall time: on a loaded machine the imports alone can take
    many wall seconds) and ``ready()`` holds, to the whole group as a terminal does or to the
    command alone.
    Returns (exit code, stderr, seconds from SIGINT to exit); fails if it does not exit within
    :data:`PROMPT` or leaves a process of its group running."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    # SIGINT restored to the default, so Python installs its handler even when this test runs
    # in the background (a shell's background job ignores SIGINT)
    proc = subprocess.Popen([sys.executable, "-m", "verify.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 300
        while ((_group_cpu_seconds(proc.pid) < after_cpu or not ready()) and time.monotonic() < deadline
               and proc.poll() is None):
            time.sleep(0.05)
        assert proc.poll() is None, ("finished before the interrupt", proc.communicate())
        t0 = time.monotonic()
        if to_group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=PROMPT)
        except subprocess.TimeoutExpired:
            pytest.fail(f"cbfcert {' '.join(args)}: still running {PROMPT:.0f} s after SIGINT")
        seconds = time.monotonic() - t0
        deadline = time.monotonic() + 10  # the command's workers: stopped by it, reaped by init
        while _running_in_group(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _running_in_group(proc.pid) == [], "processes left running after the interrupt"
    finally:
        if proc.poll() is None:  # reap it and close its pipes, so no later test inherits warnings
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # workers, should any have survived
    return proc.returncode, err, seconds


def _assert_interrupted(code: int, err: str) -> None:
    assert code == 130, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("interrupted"), err


def _stress(tmp_path: Path, name: str) -> list[str]:
    # a search that runs for minutes
    return ["stress", "touching_zero", "--trials", "100000", "--out", str(tmp_path / name), "--json"]


def test_ctrl_c_exits_130_without_traceback(tmp_path: Path) -> None:
    code, err, _ = _interrupt(_stress(tmp_path, "st"), tmp_path, after_cpu=4.0, to_group=False)
    _assert_interrupted(code, err)
    assert err.strip() == "interrupted"


@contextlib.contextmanager
def _cpu_burners(n: int):
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for b in burners:
            b.kill()
            b.wait()


@pytest.mark.slow
def test_ctrl_c_at_many_moments_under_load(tmp_path: Path) -> None:
    """Interrupts at 12 moments of ``stress`` (imports, strategy set-up, search), on a machine
    kept busy: each one ends the command. (Hypothesis's gc callback used to swallow about one
    Ctrl-C in ten: this test then failed two times in three.)"""
    with _cpu_burners(2):
        for i, after in enumerate([0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.5, 2.9, 3.3, 3.7, 4.2]):
            code, err, _ = _interrupt(_stress(tmp_path, f"st{i}"), tmp_path, after_cpu=after,
                                      to_group=bool(i % 2))
            _assert_interrupted(code, err)


#: The long commands: (name, arguments, CPU seconds of the group before the interrupt: about
#: 40 % of the command's work on an idle machine, so the interrupt lands inside the work).
LONG_COMMANDS = [
    # a robust certificate (lag and measurement errors) under a tolerance: the exact pieces, then
    # the inflated set's; ~2.2 CPU s in all on an idle machine, ~0.9 s of it imports (issue 14
    # made the provers fast: there is no certify of many seconds left among the examples)
    ("certify", ["certify", str(EXAMPLES / "touching_zero.toml"), "--lag", "0.5", "--error-h", "0.3",
                 "--error-v", "0.1", "--tolerance", "1", "--time-budget", "600", "--no-report", "--out", "OUT"], 1.3),
    ("region", ["region", str(EXAMPLES / "molnar_chart.toml"), "--axes", "alpha,beta", "--range", "alpha=0:1.2",
                "--range", "beta=0:1.2", "--tightness", "0.999", "--time-budget", "600", "--out", "OUT"], 2.0),
    # the robust region of the truck at 10 Hz with 0.5 s lag: more than a minute with two workers
    ("region-workers", ["region", str(EXAMPLES / "touching_zero_truck.toml"), "--dt-c", "0.1", "--lag", "0.5",
                        "--lag-window", "0.5", "--time-budget", "600", "--workers", "2", "--out", "OUT"], 3.0),
    # 1066 points (about a minute); interrupted once three are in sweep.jsonl (see below)
    ("sweep", ["sweep", str(EXAMPLES / "touching_zero.toml"), "--over", "alpha=0.1:0.9:41",
               "--over", "beta=0.1:0.6:26", "--workers", "2", "--time-budget", "30", "--out", "OUT"], 0.0),
    # a robust envelope of the truck along alpha: ~4.3 CPU s on an idle machine, ~1 s of it imports
    ("envelope", ["envelope", str(EXAMPLES / "touching_zero_truck.toml"), "--dt-c", "0.1", "--lag", "0.5",
                  "--lag-window", "0.5", "--over", "ccc.alpha", "--rel-width", "0.0000001", "--time-budget", "60",
                  "--out", "OUT"], 2.0),
    ("implementation-limit", ["implementation-limit", str(EXAMPLES / "touching_zero.toml"), "--over", "lag",
                              "--out", "OUT"], 4.0),
]


@pytest.mark.slow
@pytest.mark.parametrize("name,args,after", LONG_COMMANDS, ids=[c[0] for c in LONG_COMMANDS])
def test_every_long_command_exits_130_on_ctrl_c(tmp_path: Path, name: str, args: list[str], after: float) -> None:
    out = tmp_path / "out"
    args = [str(out) if a == "OUT" else a for a in args]
    results = out / "sweep.jsonl"

    def ready() -> bool:  # a sweep: inside the work once points are done (a header line, then one per point)
        return name != "sweep" or (results.exists() and len(results.read_bytes().splitlines()) >= 4)

    code, err, _ = _interrupt(args, tmp_path, after_cpu=after, to_group=True, ready=ready)
    _assert_interrupted(code, err)
    if name == "sweep":  # the finished points are kept, and the line says how to continue
        assert "--resume" in err.strip().splitlines()[-1], err
        assert len(results.read_bytes().splitlines()) >= 4
    assert not list(out.rglob("*.tmp*")), "a half-written temporary file was left"


@pytest.mark.slow
def test_report_exits_130_on_ctrl_c(tmp_path: Path) -> None:
    # the result to render: a certificate (certify writes it in ~3 s)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-m", "verify.cli", "certify", str(EXAMPLES / "touching_zero.toml"), "--no-report",
                    "--out", str(tmp_path / "cert"), "--json"], env=env, cwd=tmp_path, check=True,
                   capture_output=True, timeout=600)
    out = tmp_path / "rep"
    # md and pdf take ~1.5 CPU s in all; 0.6 s is inside the imports of the renderer or the rendering
    code, err, _ = _interrupt(["report", str(tmp_path / "cert" / "certificate.json"), "--format", "md,pdf",
                               "--out", str(out)], tmp_path, after_cpu=0.6, to_group=True)
    _assert_interrupted(code, err)
    assert not list(out.rglob("*.tmp*")) if out.exists() else True, "a half-written temporary file was left"
