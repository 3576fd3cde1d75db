"""Executable documentation: run the ``$ cbfcert ...`` lines of ```console blocks and compare.

A console block is a fenced block opened with three backticks and ``console``. Each line
``$ cbfcert ARGS`` is a command; the lines after it, up to the next ``$`` line or the end
of the block, are its expected output (stdout and stderr, interleaved as printed). In the
expected text

- a line that is exactly ``...`` matches any number of lines (also none);
- ``...`` inside a line matches any text within that line;

so timings, dates and float noise are marked ``...``. Trailing spaces are ignored (editors
strip them; rich pads table titles with them). A command that should exit with a
code other than 0 ends with ``  # exit N`` (the comment is not passed to the command).

The commands of one block run one after the other in one fresh temporary directory (a
later command may read what an earlier one wrote); every repository path a command names
(``examples/...``, ``controllers/...``) is symlinked into that directory first, and
nothing else is there. They run as ``python -m verify.cli`` with ``PYTHONPATH`` = the
repository root, ``COLUMNS=100`` and unbuffered output.

    PYTHONPATH=. python tests/readme_blocks.py --check README.md docs/*.md
    PYTHONPATH=. python tests/readme_blocks.py --update README.md

``--update`` re-runs every block and rewrites the expected output in place, keeping each
``...`` line and each line with ``...`` markers where the new output still matches it.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ELLIPSIS = "..."
_FENCE = re.compile(r"^```console[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
_EXIT = re.compile(r"\s+#\s*exit\s+(\d+)\s*$")
TIMEOUT = 300


@dataclass
class Command:
    """One ``$ cbfcert ...`` line and its expected output lines."""

    line: str  # the text after "$ ", as written
    args: list[str]  # arguments after "cbfcert"
    exit_code: int
    expected: list[str] = field(default_factory=list)


@dataclass
class Block:
    """One console block: its span in the file and its commands."""

    path: Path
    start: int  # offset of the block body in the file text
    end: int
    lineno: int  # line of the opening fence (1-based)
    commands: list[Command]

    @property
    def label(self) -> str:
        try:
            name = self.path.resolve().relative_to(ROOT)
        except ValueError:
            name = self.path
        return f"{name}:{self.lineno}"


class BlockError(ValueError):
    """A console block that cannot be run as written."""


def parse_command(text: str) -> Command:
    m = _EXIT.search(text)
    code = int(m.group(1)) if m else 0
    body = text[: m.start()] if m else text
    argv = shlex.split(body)
    if not argv or argv[0] != "cbfcert":
        raise BlockError(f"only `$ cbfcert ...` commands can be run, not `$ {text}`")
    return Command(line=text, args=argv[1:], exit_code=code)


def parse_blocks(path: Path, text: str | None = None) -> list[Block]:
    """Every console block of ``path`` that contains at least one ``$`` line."""
    text = path.read_text(encoding="utf-8") if text is None else text
    blocks = []
    for m in _FENCE.finditer(text):
        body = m.group(1)
        cmds: list[Command] = []
        for line in body.splitlines():
            if line.startswith("$ "):
                cmds.append(parse_command(line[2:]))
            elif cmds:
                cmds[-1].expected.append(line.rstrip())
            elif line.strip():
                raise BlockError(f"{path}:{text.count(chr(10), 0, m.start()) + 1}: output before "
                                 "the first `$ cbfcert` line")
        if cmds:
            blocks.append(Block(path=path, start=m.start(1), end=m.end(1),
                                lineno=text.count("\n", 0, m.start()) + 1, commands=cmds))
    return blocks


# ---------------------------------------------------------------------------------------
# matching
# ---------------------------------------------------------------------------------------
def _line_regex(line: str) -> str:
    return ".*?".join(re.escape(part) for part in line.split(ELLIPSIS))


def line_matches(expected: str, actual: str) -> bool:
    """One expected line (``...`` inside it matches any text) against one output line."""
    return re.fullmatch(_line_regex(expected), actual) is not None


def output_matches(expected: list[str], actual: list[str]) -> bool:
    """The expected lines (with ``...`` lines and markers) against the output lines."""
    parts = []
    for line in expected:
        parts.append(r"(?:[^\n]*\n)*?" if line.strip() == ELLIPSIS else _line_regex(line) + r"\n")
    text = "".join(a + "\n" for a in actual)
    return re.fullmatch("".join(parts), text) is not None


def _similar(expected: str, actual: str) -> bool:
    """A changed line: the same line with other numbers or spacing (difflib ratio >= 0.6)."""
    text = expected.replace(ELLIPSIS, "")
    return bool(text.strip()) and difflib.SequenceMatcher(None, text, actual).ratio() >= 0.6


def refresh(expected: list[str], actual: list[str]) -> list[str]:
    """New expected lines for ``actual``, keeping ``...`` where it still fits.

    The expected lines are aligned with the output lines (a weighted longest common
    subsequence): an expected line that still matches an output line (:func:`line_matches`)
    is kept as written, markers included; an expected line that is merely similar to one
    (a changed line) is replaced by that output line. Output lines between two aligned
    pairs are written out verbatim, except that where the expected text had a ``...`` line
    in that gap, one ``...`` line covers them.
    """
    n, m = len(expected), len(actual)
    lit = [e.strip() != ELLIPSIS for e in expected]

    def weight(i: int, j: int) -> int:
        if not lit[i]:
            return 0
        if line_matches(expected[i], actual[j]):
            return 3
        return 1 if _similar(expected[i], actual[j]) else 0

    W = [[weight(i, j) for j in range(m)] for i in range(n)]
    # L[i][j]: best alignment weight of expected[i:] and actual[j:]
    L = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n - 1, -1, -1):
        for j in range(m - 1, -1, -1):
            best = max(L[i + 1][j], L[i][j + 1])
            if W[i][j]:
                best = max(best, L[i + 1][j + 1] + W[i][j])
            L[i][j] = best
    pairs = []
    i = j = 0
    while i < n and j < m:
        if W[i][j] and L[i][j] == L[i + 1][j + 1] + W[i][j]:
            pairs.append((i, j))
            i += 1
            j += 1
        elif L[i + 1][j] >= L[i][j + 1]:
            i += 1
        else:
            j += 1
    out: list[str] = []
    pi, pj = -1, -1
    for i, j in [*pairs, (n, m)]:
        gap_e = expected[pi + 1: i]
        gap_a = actual[pj + 1: j]
        if any(e.strip() == ELLIPSIS for e in gap_e):
            out.append(ELLIPSIS)
        else:
            out.extend(gap_a)
        if i < n:
            out.append(expected[i] if W[i][j] == 3 else actual[j])
        pi, pj = i, j
    if not output_matches(out, actual):  # pragma: no cover - by construction
        return list(actual)
    return out


# ---------------------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------------------
SHIPPED_DIRS = ("examples", "controllers", "docs")  # what a command may read from the repository


def _used_paths(args: list[str]) -> set[str]:
    """The shipped folders (:data:`SHIPPED_DIRS`) whose files the arguments name."""
    used = set()
    for a in args:
        for piece in a.split("="):
            parts = Path(piece).parts
            if parts and parts[0] in SHIPPED_DIRS and (ROOT / piece).exists():
                used.add(parts[0])
    return used


@dataclass
class Run:
    command: Command
    output: list[str]
    exit_code: int

    @property
    def ok(self) -> bool:
        return self.exit_code == self.command.exit_code and output_matches(self.command.expected, self.output)


def run_block(block: Block, workdir: Path | None = None) -> list[Run]:
    """Run the commands of ``block`` in a fresh temporary directory (or ``workdir``)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="100", PYTHONUNBUFFERED="1",
               TERM="dumb", NO_COLOR="1")
    env.pop("FORCE_COLOR", None)
    runs = []
    with tempfile.TemporaryDirectory(prefix="readme-") as tmp:
        cwd = Path(workdir) if workdir is not None else Path(tmp)
        for cmd in block.commands:
            for top in sorted(_used_paths(cmd.args)):
                link = cwd / top
                if not link.exists():
                    link.symlink_to(ROOT / top)
            res = subprocess.run([sys.executable, "-m", "verify.cli", *cmd.args], cwd=cwd, env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 timeout=TIMEOUT)
            runs.append(Run(command=cmd, output=[ln.rstrip() for ln in res.stdout.splitlines()],
                            exit_code=res.returncode))
    return runs


def describe_failure(block: Block, runs: list[Run]) -> str:
    lines = [f"{block.label}: the block's output differs from what the commands print now"]
    for r in runs:
        if r.ok:
            continue
        lines.append(f"$ cbfcert {' '.join(r.command.args)}   (exit {r.exit_code}, "
                     f"expected {r.command.exit_code})")
        lines.append("--- expected")
        lines.extend(r.command.expected)
        lines.append("--- printed")
        lines.extend(r.output)
    lines.append(f"refresh with: PYTHONPATH=. python tests/readme_blocks.py --update {block.path}")
    return "\n".join(lines)


def update_file(path: Path) -> int:
    """Re-run every block of ``path`` and rewrite the expected outputs; returns blocks changed."""
    text = path.read_text(encoding="utf-8")
    blocks = parse_blocks(path, text)
    changed = 0
    for block in reversed(blocks):  # from the end, so earlier offsets stay valid
        runs = run_block(block)
        body = []
        for r in runs:
            line = r.command.line
            if r.exit_code != r.command.exit_code:
                line = _EXIT.sub("", line) + (f"  # exit {r.exit_code}" if r.exit_code else "")
            body.append("$ " + line)
            body.extend(refresh(r.command.expected, r.output))
        new = "\n".join(body) + "\n"
        if new != text[block.start: block.end]:
            changed += 1
            text = text[: block.start] + new + text[block.end:]
    path.write_text(text, encoding="utf-8")
    return changed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run or refresh the console blocks of Markdown files.")
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="run the blocks; exit 1 on a difference")
    mode.add_argument("--update", action="store_true", help="rewrite the blocks' outputs in place")
    ap.add_argument("files", nargs="+", type=Path)
    args = ap.parse_args(argv)
    status = 0
    for path in args.files:
        if args.update:
            n = update_file(path)
            print(f"{path}: {n} block(s) updated")
            continue
        for block in parse_blocks(path):
            runs = run_block(block)
            if all(r.ok for r in runs):
                print(f"{block.label}: ok")
            else:
                status = 1
                print(describe_failure(block, runs))
    return status


if __name__ == "__main__":
    sys.exit(main())
