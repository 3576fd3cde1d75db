"""The parameter-sweep runner: grids, keys, JSON-lines streaming, resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from fractions import Fraction
from pathlib import Path

import pytest

from controllers.errors import CertificateError, ConfigError
from verify.sweep import (
    SweepError,
    grid,
    load_sweep,
    parse_over,
    point_key,
    read_sweep_records,
    run_sweep,
)

REPO = Path(__file__).resolve().parents[2]

# The task module lives in a file of its own so that spawned workers (and the killed
# subprocess) import exactly the same top-level functions.
TASKS = textwrap.dedent(
    """
    import os
    import time
    from fractions import Fraction

    AXES = ["kappa=0.2:0.8:7", "h_st=1,5,10,20"]  # 28 points

    def cheap_task(point):
        time.sleep(float(os.environ.get("CBFCERT_TEST_SLEEP", "0.02")))
        kappa, h_st = Fraction(point["kappa"]), Fraction(point["h_st"])
        h_go = h_st + Fraction(30) / kappa
        return {"h_go": str(h_go), "h_go_float": float(h_go)}

    def failing_task(point):
        if Fraction(point["kappa"]) == Fraction(1, 2):
            raise ValueError("kappa = 1/2 is unlucky")
        return cheap_task(point)

    def not_a_dict(point):
        return [1, 2]
    """
)


@pytest.fixture()
def tasks(tmp_path, monkeypatch):
    (tmp_path / "sweep_tasks_mod.py").write_text(TASKS)
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers inherit sys.path
    import importlib

    mod = importlib.import_module("sweep_tasks_mod")
    yield mod
    sys.modules.pop("sweep_tasks_mod", None)


# ---------------------------------------------------------------------------------------
# axes, grids, keys
# ---------------------------------------------------------------------------------------


def test_parse_over_range_is_exact():
    name, values = parse_over("kappa=0.1:0.9:17")
    assert name == "kappa" and len(values) == 17
    assert values[0] == Fraction(1, 10) and values[-1] == Fraction(9, 10)
    assert values[1] == Fraction("0.15") and all(isinstance(v, Fraction) for v in values)


def test_parse_over_forms():
    assert parse_over("h_st=1,5,10") == ("h_st", [Fraction(1), Fraction(5), Fraction(10)])
    assert parse_over(" alpha = 0.4 ") == ("alpha", [Fraction(2, 5)])
    assert parse_over("x=0:1:3")[1] == [Fraction(0), Fraction(1, 2), Fraction(1)]
    assert parse_over("x=2:2:1")[1] == [Fraction(2)]


@pytest.mark.parametrize(
    "text",
    ["kappa", "kappa=", "1kappa=0.1", "kappa=0.1:0.9", "kappa=0.1:0.9:x", "kappa=0.1:0.9:0",
     "kappa=0.1:0.9:1", "kappa=a,b", "kappa=0.1,0.1", "class=1"],
)
def test_parse_over_rejects(text):
    with pytest.raises(ConfigError):
        parse_over(text)


def test_grid_order_and_product():
    pts = grid(["a=1,2", "b=0.5:1.5:3"])
    assert [(p["a"], p["b"]) for p in pts] == [
        (1, Fraction(1, 2)), (1, 1), (1, Fraction(3, 2)),
        (2, Fraction(1, 2)), (2, 1), (2, Fraction(3, 2)),
    ]
    assert grid({"x": [1, 2]}) == [{"x": 1}, {"x": 2}]
    with pytest.raises(ConfigError, match="twice"):
        grid(["a=1", ("a", [2])])
    with pytest.raises(ConfigError, match="no values"):
        grid([("a", [])])


def test_point_key_is_canonical():
    k = point_key({"kappa": 0.6, "h_st": 5})
    assert k == "h_st=5,kappa=0.6"
    assert point_key({"h_st": Fraction(5), "kappa": Fraction(3, 5)}) == k
    assert point_key({"kappa": Fraction(1, 3)}) == "kappa=1/3"
    assert point_key({"kappa": "0.6"}) != point_key({"kappa": 0.6})
    assert point_key({"variant": "plain", "on": True}) == 'on=true,variant="plain"'
    with pytest.raises(ConfigError):
        point_key({"kappa": [1]})


# ---------------------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------------------


def _keys_in_file(path: Path) -> list[str]:
    return [json.loads(line)["key"] for line in path.read_text().splitlines()]


def test_local_sweep(tasks, tmp_path):
    pts = grid(tasks.AXES)
    out = tmp_path / "a.jsonl"
    seen = []
    recs = run_sweep(tasks.cheap_task, pts, out, workers=2, progress=lambda d, t, r: seen.append((d, t)))
    assert [r["key"] for r in recs] == [point_key(p) for p in pts]  # grid order
    assert seen[-1] == (28, 28) and len(seen) == 28
    keys = _keys_in_file(out)
    assert sorted(keys) == sorted(point_key(p) for p in pts)
    results = load_sweep(out)
    assert results["h_st=5,kappa=0.6"] == {"h_go": "55", "h_go_float": 55.0}
    assert recs[0]["point"] == {"h_st": "1", "kappa": "0.2"}
    # an existing file is neither clobbered nor silently extended
    with pytest.raises(ConfigError, match="resume"):
        run_sweep(tasks.cheap_task, pts, out, workers=2)
    again = run_sweep(tasks.cheap_task, pts, out, workers=2, resume=True)
    assert again == recs and _keys_in_file(out) == keys
    # overwrite starts afresh
    run_sweep(tasks.cheap_task, pts[:3], out, workers=1, overwrite=True)
    assert len(_keys_in_file(out)) == 3


def test_resume_after_kill(tasks, tmp_path):
    """Kill a running sweep (SIGKILL to its process group), leave a truncated line, resume:
    the final file equals an uninterrupted run, and no key appears twice."""
    pts = grid(tasks.AXES)
    total = len(pts)
    script = tmp_path / "run_it.py"
    script.write_text(textwrap.dedent(
        """
        import sys
        sys.path.insert(0, sys.argv[1])
        from sweep_tasks_mod import AXES, cheap_task
        from verify.sweep import grid, run_sweep

        if __name__ == "__main__":
            run_sweep(cheap_task, grid(AXES), sys.argv[2], executor="local", workers=2)
        """
    ))
    out = tmp_path / "killed.jsonl"
    env = dict(os.environ, PYTHONPATH=str(REPO), CBFCERT_TEST_SLEEP="0.15")
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path), str(out)], env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            if out.exists() and out.read_text().count("\n") >= 6:
                break
            if proc.poll() is not None:
                pytest.fail(f"sweep subprocess ended early: {proc.stderr.read().decode()}")
            time.sleep(0.02)
        else:
            pytest.fail("sweep subprocess wrote no results in time")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the subprocess and its workers
        proc.wait(timeout=10)
        proc.stderr.close()
    done_before = out.read_text().count("\n")
    assert 6 <= done_before < total
    with out.open("a") as fh:  # a line cut off mid-write
        fh.write('{"key":"h_st=20,kappa=0.8","point":{"h_st":"2')

    ran = []
    recs = run_sweep(tasks.cheap_task, pts, out, workers=2, resume=True,
                     progress=lambda d, t, r: ran.append(r["key"]))
    assert len(ran) == total - done_before  # only the missing points ran
    keys = _keys_in_file(out)  # every line is complete JSON now
    assert len(keys) == len(set(keys)) == total
    assert len(recs) == total

    reference = tmp_path / "reference.jsonl"
    run_sweep(tasks.cheap_task, pts, reference, workers=2)
    assert load_sweep(out) == load_sweep(reference)


def test_truncated_last_line_is_ignored(tmp_path):
    path = tmp_path / "t.jsonl"
    path.write_text('{"key":"a=1","point":{"a":"1"},"result":{"x":1}}\n{"key":"a=2","poi')
    assert load_sweep(path) == {"a=1": {"x": 1}}
    path.write_text('{"key":"a=1","result":{}}\nnot json\n{"key":"a=2","result":{}}\n')
    with pytest.raises(CertificateError, match="line 2"):
        read_sweep_records(path)
    path.write_text('{"key":"a=1","result":{}}\n{"key":"a=1","result":{}}\n')
    with pytest.raises(CertificateError, match="twice"):
        load_sweep(path)


def test_errors_raise_or_record(tasks, tmp_path):
    pts = grid(tasks.AXES)
    out = tmp_path / "e.jsonl"
    with pytest.raises(SweepError, match="unlucky") as info:
        run_sweep(tasks.failing_task, pts, out, workers=2)
    assert isinstance(info.value.__cause__, ValueError)
    written = set(_keys_in_file(out))
    assert written and not any("kappa=0.5" in k for k in written)
    # the fixed task finishes the sweep
    run_sweep(tasks.cheap_task, pts, out, workers=2, resume=True)
    assert len(load_sweep(out)) == len(pts)

    out2 = tmp_path / "r.jsonl"
    recs = run_sweep(tasks.failing_task, pts, out2, workers=2, on_error="record")
    errors = [r for r in recs if "error" in r]
    assert len(errors) == 4 and all("unlucky" in r["error"] for r in errors)
    assert len(load_sweep(out2)) == len(pts) - 4
    bad = run_sweep(tasks.not_a_dict, pts[:2], tmp_path / "n.jsonl", workers=1, on_error="record")
    assert all("not a dict" in r["error"] for r in bad)


def test_argument_checks(tasks, tmp_path):
    pts = grid(tasks.AXES)[:2]
    out = tmp_path / "x.jsonl"
    with pytest.raises(ConfigError, match="executor"):
        run_sweep(tasks.cheap_task, pts, out, executor="slurm")
    with pytest.raises(ConfigError, match="workers"):
        run_sweep(tasks.cheap_task, pts, out, workers=0)
    with pytest.raises(ConfigError, match="twice"):
        run_sweep(tasks.cheap_task, pts + pts[:1], out)
    with pytest.raises(ConfigError, match="scheduler"):
        run_sweep(tasks.cheap_task, pts, out, scheduler="tcp://x:1")
    assert not out.exists() or out.stat().st_size == 0


# ---------------------------------------------------------------------------------------
# heatmap of a sweep
# ---------------------------------------------------------------------------------------


def test_heatmap(tmp_path):
    from matplotlib.figure import Figure

    from reports.charts import heatmap

    png, svg = heatmap(
        tmp_path / "verdicts.png", x_values=["0.2", "0.4", "3/5"], y_values=[1, 5],
        values=[["certified", "falsified", None], ["inconclusive", "certified-with-tolerance", "certified"]],
        x_name="kappa [1/s]", y_name="h_st [m]", title="verdicts", annotate=True,
    )
    assert png.name == "verdicts.png" and svg.name == "verdicts.svg" and png.stat().st_size > 1000
    ax = Figure().add_subplot()
    assert heatmap(ax, x_values=[0.1, 0.2], y_values=[1], values=[[1.5, None]], x_name="x",
                   y_name="y", value_label="area [1/s^2]") is ax
    with pytest.raises(ValueError, match="shape"):
        heatmap(ax, x_values=[0.1], y_values=[1, 2], values=[[1]], x_name="x", y_name="y")
