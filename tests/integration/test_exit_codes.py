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
        time.sleep(8)  # past the imports, inside the search
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err and err.strip().endswith("interrupted")
