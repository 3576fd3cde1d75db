"""BENCHMARKS.md is readable tables: no raw JSON reaches it (README, "Performance")."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from hypothesis import given, strategies as st

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("bench_run", ROOT / "tests" / "benchmarks" / "run.py")
run = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run)

scalars = st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False) | st.text("abcxyz019 .", max_size=8)
json_docs = st.recursive(scalars, lambda kids: st.lists(kids, max_size=4)
                         | st.dictionaries(st.text("abcxyz_", min_size=1, max_size=5), kids, max_size=4), max_leaves=20)


def _has_json(lines: list[str]) -> bool:
    text = "\n".join(lines)
    return '{"' in text or "[{" in text or "```json" in text


@given(json_docs)
def test_render_never_prints_raw_json(doc):
    assert not _has_json(run.render_generic(doc))
    assert not _has_json(run.render_generic({"rows": [{"a": doc, "b": 1}]}))


def test_nested_cells_and_columns_are_left_to_the_json_file():
    rows = [{"route": "track", "runs": [{"build": 0.1}], "rel": {"clarabel": 2e-7}}]
    table = run._table(rows)
    assert table[0] == "| route | rel |"
    assert "clarabel: 2.000e-07" in table[2]


def test_committed_benchmarks_md_has_no_raw_json():
    text = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")
    assert '{"' not in text and "```json" not in text


def test_rows_of_different_kinds_get_their_own_tables_without_empty_columns():
    rows = [{"benchmark": "certify", "instance": "track", "engine_s": 0.2, "checker_s": None},
            {"benchmark": "verify-certificate", "instance": "track", "engine_s": None, "checker_s": 0.06}]
    lines = run._grouped_tables(rows)
    assert "**certify**" in lines and "**verify-certificate**" in lines
    assert "| instance | engine_s |" in lines and "| instance | checker_s |" in lines
