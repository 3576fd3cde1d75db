"""The ``cbfcert`` command line: one click group; each command lives in ``verify/commands/``.

Every module ``verify/commands/<name>.py`` that defines a module-level ``command``
(a :class:`click.Command`) is added automatically, so commands are added without
editing this file.

Exit codes (:mod:`verify.exit_codes`, shown in every ``--help``): 0 success
(proven/certified), 1 a property fails (refuted/falsified/violated/invalid), 2 bad input
or usage, 3 undecided (unknown/inconclusive), 130 interrupted (Ctrl-C, SIGTERM).

:func:`main` turns every way bad input can surface into one message on stderr and exit
code 2, never a traceback: a :class:`~controllers.errors.CbfcertError`, an ``OSError`` on a
user's path, a ``UnicodeDecodeError``, a ``RecursionError`` (a file nested too deeply) and
Python's "too many digits" ``ValueError``. An interrupt prints one line (with the
``--resume`` hint where a command gives one) and exits 130. Any other exception is a bug
and shows its traceback.
"""

from __future__ import annotations

import os
import sys

from .interrupts import exit_while_loading, forget_caught_interrupt, interrupt_guard, loading_done

# a Ctrl-C while the program loads click and the commands exits 130 quietly (nothing to clean up)
_LOADING = exit_while_loading(__name__ == "__main__" or os.path.basename(sys.argv[0]) == "cbfcert")

import importlib  # noqa: E402
import pkgutil  # noqa: E402

import click  # noqa: E402

from controllers.errors import CbfcertError  # noqa: E402

from .exit_codes import ExitCode, Interrupted, exit_code_epilog  # noqa: E402

__all__ = ["cli", "main", "EXIT_OK", "EXIT_FAIL", "EXIT_BAD_INPUT", "EXIT_UNDECIDED", "EXIT_INTERRUPTED"]

EXIT_OK = int(ExitCode.OK)
EXIT_FAIL = int(ExitCode.FAILED)
EXIT_BAD_INPUT = int(ExitCode.BAD_INPUT)
EXIT_UNDECIDED = int(ExitCode.UNDECIDED)
EXIT_INTERRUPTED = int(ExitCode.INTERRUPTED)


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("cbfcert")
    except Exception:  # not installed (running from a checkout)
        return "0.1.0+checkout"


@click.group(context_settings={"help_option_names": ["-h", "--help"]},
             epilog="\b\nExit codes: 0 success, 1 the property fails, 2 bad input or usage, "
                    "3 undecided, 130 interrupted;\n`cbfcert COMMAND --help` says what each means there.")
@click.version_option(_version(), "--version", prog_name="cbfcert")
def cli() -> None:
    """Certify connected cruise controllers of automated trucks (CBF condition, exact certificates)."""


def _state_rules(cmd: click.Command) -> None:
    """Append each numeric option's rule (finite, range, unit) to its help text."""
    from .commands._options import Real, Whole

    for param in cmd.params:
        if isinstance(param, click.Option) and isinstance(param.type, (Real, Whole)):
            rule = f"[{param.type.rule()}]"
            if rule not in (param.help or ""):
                param.help = f"{param.help} {rule}" if param.help else rule


def _add_commands() -> None:
    from . import commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        cmd = getattr(mod, "command", None)
        if isinstance(cmd, click.Command):
            _state_rules(cmd)
            epilog = exit_code_epilog(cmd.name)
            cmd.epilog = f"{cmd.epilog}\n\n{epilog}" if cmd.epilog else epilog
            cli.add_command(cmd)


_add_commands()
loading_done(_LOADING)


def _bad_input_reason(err: BaseException) -> str | None:
    """The message for a builtin exception that means bad input, or ``None`` (a bug)."""
    if isinstance(err, OSError):
        where = err.filename if err.filename is not None else ""
        return f"{where}: {err.strerror or err}" if where else f"{err.strerror or err}"
    if isinstance(err, UnicodeDecodeError):
        return f"a file is not UTF-8 text (byte {err.start}); pass UTF-8 text files"
    if isinstance(err, RecursionError):
        return "an input is nested too deeply to read; pass a file cbfcert wrote or documents"
    if isinstance(err, MemoryError):
        return "an input is too large to hold in memory"
    if isinstance(err, ValueError) and "integer string conversion" in str(err):
        return "an input holds an integer with more than 4300 digits; no parameter needs one"
    if isinstance(err, ValueError) and "embedded null byte" in str(err):
        return "a path contains a NUL character; pass an ordinary path"
    return None


def _interrupt_exit(exc: BaseException | None) -> None:
    line = exc.line() if isinstance(exc, Interrupted) else "interrupted"
    click.echo(f"{line}", err=True)
    forget_caught_interrupt()  # else `python -m verify.cli` may end by SIGINT, not with 130
    sys.exit(EXIT_INTERRUPTED)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: run the CLI, mapping errors to the codes of :mod:`verify.exit_codes`."""
    with interrupt_guard():
        try:
            rv = cli.main(args=argv, prog_name="cbfcert", standalone_mode=False)
        except click.exceptions.Abort as err:  # click turns KeyboardInterrupt into Abort
            cause = err.__cause__ or err.__context__
            if isinstance(cause, KeyboardInterrupt) or cause is None:
                _interrupt_exit(cause)
            click.echo("aborted (end of input)", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except KeyboardInterrupt as err:
            _interrupt_exit(err)
        except CbfcertError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except click.ClickException as err:  # usage errors: exit 2 like click does
            err.show()
            sys.exit(EXIT_BAD_INPUT)
        except click.exceptions.Exit as err:
            sys.exit(err.exit_code)
        except (OSError, UnicodeDecodeError, RecursionError, MemoryError, ValueError) as err:
            reason = _bad_input_reason(err)
            if reason is None:
                raise
            if isinstance(err, BrokenPipeError):  # `cbfcert ... | head`: the reader left
                _silence_stdout()
            click.echo(f"error: {reason}", err=True)
            sys.exit(EXIT_BAD_INPUT)
    sys.exit(rv if isinstance(rv, int) else EXIT_OK)


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
