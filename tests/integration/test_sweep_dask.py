"""The Dask executor of the sweep runner gives the same results as the local pool."""

from __future__ import annotations

import importlib
import json
import logging
import os
import sys
import textwrap

import pytest

pytest.importorskip("distributed", reason="optional dependency: pip install 'cbfcert[dask]'")

from verify.sweep import grid, load_sweep, point_key, run_sweep  # noqa: E402

TASKS = textwrap.dedent(
    """
    import time
    from fractions import Fraction

    AXES = ["kappa=0.2:0.8:4", "h_st=1,5,10"]  # 12 points

    def cheap_task(point):
        time.sleep(0.02)
        kappa, h_st = Fraction(point["kappa"]), Fraction(point["h_st"])
        return {"h_go": str(h_st + Fraction(30) / kappa)}
    """
)


@pytest.fixture()
def tasks(tmp_path, monkeypatch):
    (tmp_path / "dask_tasks_mod.py").write_text(TASKS)
    monkeypatch.syspath_prepend(str(tmp_path))
    # Dask worker processes import the task module by name: give them the path too
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    mod = importlib.import_module("dask_tasks_mod")
    yield mod
    sys.modules.pop("dask_tasks_mod", None)


def test_dask_local_cluster_matches_local(tasks, tmp_path):
    pts = grid(tasks.AXES)
    local, dask = tmp_path / "local.jsonl", tmp_path / "dask.jsonl"
    run_sweep(tasks.cheap_task, pts, local, executor="local", workers=2)
    recs = run_sweep(tasks.cheap_task, pts, dask, executor="dask", workers=2)
    assert [r["key"] for r in recs] == [point_key(p) for p in pts]
    assert load_sweep(dask) == load_sweep(local)
    keys = [json.loads(line)["key"] for line in dask.read_text().splitlines()]
    assert len(keys) == len(set(keys)) == len(pts)


def test_dask_given_client_is_left_open(tasks, tmp_path):
    from distributed import Client, LocalCluster

    pts = grid(tasks.AXES)[:4]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        with Client(cluster) as client:
            out = tmp_path / "c.jsonl"
            run_sweep(tasks.cheap_task, pts, out, executor="dask", scheduler=client)
            assert client.status == "running"
            assert len(load_sweep(out)) == 4
