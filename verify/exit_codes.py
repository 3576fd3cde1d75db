"""Exit codes of every ``cbfcert`` command, defined once.

Every command uses the same five codes; what 0, 1 and 3 mean depends on the command
(:data:`COMMAND_EXIT_CODES`). 2 (bad input or usage, one message and no traceback) and 130
(interrupted by Ctrl-C or SIGTERM) mean the same everywhere. The table is rendered into
each command's ``--help`` (:func:`exit_code_epilog`) and into the README.
"""

from __future__ import annotations

import enum

__all__ = ["ExitCode", "Interrupted", "COMMAND_EXIT_CODES", "COMMON_EXIT_CODES", "exit_code_epilog", "documented_codes"]


class ExitCode(enum.IntEnum):
    """The process exit codes."""

    OK = 0  #: success: proven / certified / valid / written
    FAILED = 1  #: the property fails: refuted / falsified / violated / invalid / not reproduced
    BAD_INPUT = 2  #: bad input or usage: one message on stderr, nothing computed or written
    UNDECIDED = 3  #: undecided: unknown / inconclusive within the budget
    INTERRUPTED = 130  #: interrupted (Ctrl-C or SIGTERM; 128 + SIGINT as shells report it)


class Interrupted(KeyboardInterrupt):
    """An interrupt (Ctrl-C, SIGTERM) that carries the one line to print, e.g. how to resume.

    Parameters
    ----------
    reason : str
        What stopped the command (``"interrupted"``, ``"terminated (SIGTERM)"``).
    hint : str, optional
        What to do next, e.g. ``"continue with: cbfcert sweep ... --resume"``.
    """

    def __init__(self, reason: str = "interrupted", hint: str | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.hint = hint

    def line(self) -> str:
        return self.reason + (f"; {self.hint}" if self.hint else "")


#: Codes that mean the same for every command.
COMMON_EXIT_CODES: dict[int, str] = {
    ExitCode.BAD_INPUT: "bad input or usage (a message naming the file, key, value and rule)",
    ExitCode.INTERRUPTED: "interrupted (Ctrl-C or SIGTERM); workers are stopped",
}

#: Per command: the codes besides :data:`COMMON_EXIT_CODES` and what they mean.
COMMAND_EXIT_CODES: dict[str, dict[int, str]] = {
    "certify": {0: "certified (also certified-with-tolerance)",
                1: "falsified (an exact counterexample)",
                3: "inconclusive (pieces undecided within the budget)"},
    "check-rho": {0: "Assumption 1 proven", 1: "refuted (an exact counterexample)", 3: "unknown"},
    "region": {0: "a non-empty certified region", 1: "empty (proven: no gain of the box works)",
               3: "undecided (nothing certified, nothing proven impossible)"},
    "chart": {0: "chart written"},
    "sweep": {0: "the sweep finished (every point has a result)",
              1: "a point's task failed; the finished points are kept (rerun with --resume)"},
    "stress": {0: "no violation found", 1: "a violation found (scenario written)"},
    "simulate": {0: "no violation", 1: "a violation (b < -tol inside D after starting in C)"},
    "replay": {0: "reproduced its recorded min_b, no violation",
               1: "a violation, or NOT reproduced (min_b differs from the recorded value)"},
    "report": {0: "report written"},
    "verify-certificate": {0: "every check passed (VALID; several files: every file)",
                           1: "some check failed (INVALID; several files: the worst code of them)"},
    "pcc": {0: "a profile was found", 1: "proven infeasible (no profile meets the budget)",
            3: "no profile found, infeasibility not proven"},
    "experiment": {0: "the paper's energy ordering holds", 1: "it does not"},
    "models": {0: "listed"},
    "presets": {0: "listed"},
    "envelope": {0: "a certified value exists on the range", 1: "the search proves none does on the range",
                 3: "undecided"},
    "repair": {0: "a certified parameter set was found", 1: "proven that none exists along these parameters",
               3: "undecided (none found, none proven impossible)"},
    "case": {0: "every check of the safety case passes", 1: "a check fails"},
    "implementation-limit": {0: "a certified value exists on the range",
                             3: "not certified even at the low end of the range"},
}


def documented_codes(command: str) -> set[int]:
    """Every exit code ``command`` may return."""
    return set(COMMAND_EXIT_CODES.get(command, {0: ""})) | set(COMMON_EXIT_CODES)


def exit_code_epilog(command: str) -> str:
    """The "Exit codes" paragraph of ``command``'s ``--help`` (click keeps ``\\b`` blocks)."""
    codes = {**COMMAND_EXIT_CODES.get(command, {0: "success"}), **COMMON_EXIT_CODES}
    lines = ["\b", "Exit codes:"] + [f"  {int(c):>3}  {codes[c]}" for c in sorted(codes)]
    return "\n".join(lines)
