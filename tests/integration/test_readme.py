"""The README (and docs/) as executable documentation.

Every ```console block's ``$ cbfcert ...`` commands run from an empty temporary directory
(only the shipped files they name are linked in) and must print what the block shows,
up to the ``...`` markers, and exit with the code shown (``# exit N``, default 0). The
runner and the matching rules are in ``tests/readme_blocks.py``; refresh a block after a
change of output with ``PYTHONPATH=. python tests/readme_blocks.py --update README.md``.

Blocks that run the closed-loop search or the region computation take tens of seconds on
a loaded machine; they are marked slow. The other blocks run in the default test run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import readme_blocks as rb  # noqa: E402

sys.path.pop(0)

FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SLOW_COMMANDS = {"stress", "region", "sweep", "chart", "experiment"}


def _blocks() -> list:
    out = []
    for path in FILES:
        for block in rb.parse_blocks(path):
            slow = any(c.args and c.args[0] in SLOW_COMMANDS for c in block.commands)
            out.append(pytest.param(block, id=block.label,
                                    marks=[pytest.mark.slow] if slow else []))
    return out


BLOCKS = _blocks()


def test_the_readme_has_console_blocks() -> None:
    labels = [p.values[0].label for p in BLOCKS]
    assert sum(lab.startswith("README.md:") for lab in labels) >= 8
    names = {c.args[0] for p in BLOCKS for c in p.values[0].commands}
    assert {"presets", "models", "check-rho", "certify", "verify-certificate", "region", "pcc",
            "stress"} <= names


@pytest.mark.parametrize("block", BLOCKS)
def test_block_output_is_what_the_text_shows(block: rb.Block) -> None:
    runs = rb.run_block(block)
    assert all(r.ok for r in runs), rb.describe_failure(block, runs)


def test_every_block_shows_some_output() -> None:
    """A command whose expected text is only ``...`` checks nothing but its exit code; that is
    allowed only for a setup command followed by others in the same block."""
    empty = []
    for p in BLOCKS:
        block = p.values[0]
        last = block.commands[-1]
        real = [ln for ln in last.expected if ln.strip() and ln.strip() != rb.ELLIPSIS]
        if not real:
            empty.append(f"{block.label}: $ {last.line}")
    assert not empty, "\n".join(empty)


# --- the matcher and the refresher themselves -------------------------------------------
def test_matching_rules() -> None:
    assert rb.output_matches(["a", "...", "z"], ["a", "b", "c", "z"])
    assert rb.output_matches(["a", "...", "z"], ["a", "z"])
    assert not rb.output_matches(["a", "...", "z"], ["a", "b"])
    assert rb.output_matches(["took ... s"], ["took 1.23 s"])
    assert not rb.output_matches(["took ... s"], ["took 1.23 s", "extra"])
    assert not rb.output_matches(["x ... y"], ["x 1\n2 y"])  # ... inside a line stays in the line
    assert not rb.output_matches(["CERTIFIED"], ["FALSIFIED"])
    assert rb.output_matches([], [])


def test_refresh_keeps_markers_that_still_match() -> None:
    old = ["head (... s)", "...", "tail 1"]
    new_out = ["head (2.5 s)", "l1", "l2", "tail 2"]
    assert rb.refresh(old, new_out) == ["head (... s)", "...", "tail 2"]
    assert rb.refresh(["a ... b"], ["c"]) == ["c"]  # no longer matches: written out
    assert rb.refresh([], ["x"]) == ["x"]
    # changed lines between elisions are rewritten in place, the elisions stay
    old = ["alpha  one", "...", "beta   one", "...", "gamma  one"]
    new_out = ["alpha     one", "x", "beta      one", "y", "z", "gamma     one"]
    assert rb.refresh(old, new_out) == ["alpha     one", "...", "beta      one", "...", "gamma     one"]


def test_parse_commands_and_exit_codes(tmp_path: Path) -> None:
    md = tmp_path / "x.md"
    md.write_text("text\n```console\n$ cbfcert models --json  # exit 3\n{...}\n$ cbfcert presets\n"
                  "...\n```\n```sh\n$ cbfcert ignored\n```\n")
    (block,) = rb.parse_blocks(md)
    assert [c.args for c in block.commands] == [["models", "--json"], ["presets"]]
    assert [c.exit_code for c in block.commands] == [3, 0]
    assert block.commands[0].expected == ["{...}"]
    md.write_text("```console\n$ ls\n```\n")
    with pytest.raises(rb.BlockError):
        rb.parse_blocks(md)


def test_update_rewrites_a_block_in_place(tmp_path: Path) -> None:
    md = tmp_path / "y.md"
    md.write_text("intro\n\n```console\n$ cbfcert check-rho examples/touching_zero.toml\nstale\n```\n\nend\n")
    assert rb.update_file(md) == 1
    text = md.read_text()
    assert text.startswith("intro\n\n```console\n$ cbfcert check-rho examples/touching_zero.toml\n")
    assert "examples/touching_zero.toml: Assumption 1" in text and "stale" not in text
    assert text.endswith("```\n\nend\n")
    (block,) = rb.parse_blocks(md)
    assert all(r.ok for r in rb.run_block(block))
