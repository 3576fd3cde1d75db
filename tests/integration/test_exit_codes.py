"""Exit code 130 on Ctrl-C: the CLI turns an interrupt into a one-word message, no traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (Linux ``/proc``; elsewhere 8 s of wall time)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        time.sleep(8)
        return float("inf")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT semantics")
def test_ctrl_c_exits_130_without_traceback(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    # a search that runs for minutes; SIGINT restored to the default so Python installs
    # its KeyboardInterrupt handler even when this test runs in the background
    proc = subprocess.Popen(
        [sys.executable, "-m", "verify.cli", "stress", "touching_zero", "--trials", "100000",
         "--out", str(tmp_path / "st"), "--json"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        # past the imports, inside the search: wait for CPU time, not wall time, so that a loaded
        # machine (where the imports alone can take many wall seconds) does not interrupt them
        deadline = time.monotonic() + 120
        while _cpu_seconds(proc.pid) < 4.0 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:  # reap it and close its pipes, so no later test inherits warnings
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err and err.strip().endswith("interrupted")
