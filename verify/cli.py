"""The ``cbfcert`` command line: one click group; each command lives in ``verify/commands/``.

Every module ``verify/commands/<name>.py`` that defines a module-level ``command``
(a :class:`click.Command`) is added automatically, so commands are added without
editing this file.

Exit codes everywhere (docs/exit-codes.md): 0 success (proven/certified), 1 a property fails
(refuted/falsified/violated), 2 bad input or usage, 3 undecided (unknown/inconclusive),
130 interrupted (Ctrl-C).
A :class:`~controllers.errors.CbfcertError` becomes a one-paragraph message on stderr and
exit code 2, never a traceback; any other exception is a bug and shows one.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import click

from controllers.errors import CbfcertError

__all__ = ["cli", "main", "EXIT_OK", "EXIT_FAIL", "EXIT_BAD_INPUT", "EXIT_UNDECIDED", "EXIT_INTERRUPTED"]

EXIT_OK = 0
EXIT_FAIL = 1
EXIT_BAD_INPUT = 2
EXIT_UNDECIDED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for Ctrl-C


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("cbfcert")
    except Exception:  # not installed (running from a checkout)
        return "0.1.0+checkout"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), "--version", prog_name="cbfcert")
def cli() -> None:
    """Certify connected cruise controllers of automated trucks (CBF condition, exact certificates)."""


def _add_commands() -> None:
    from . import commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        cmd = getattr(mod, "command", None)
        if isinstance(cmd, click.Command):
            cli.add_command(cmd)


_add_commands()


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: run the CLI, mapping toolkit errors to exit code 2."""
    try:
        rv = cli.main(args=argv, prog_name="cbfcert", standalone_mode=False)
    except CbfcertError as err:
        click.echo(f"error: {err}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except click.exceptions.Abort as err:
        if isinstance(err.__cause__, KeyboardInterrupt):  # click wraps Ctrl-C in Abort
            click.echo("interrupted", err=True)
            sys.exit(EXIT_INTERRUPTED)
        click.echo("aborted", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except click.ClickException as err:  # usage errors: exit 2 like click does
        err.show()
        sys.exit(EXIT_BAD_INPUT)
    except click.exceptions.Exit as err:
        sys.exit(err.exit_code)
    sys.exit(rv if isinstance(rv, int) else EXIT_OK)


if __name__ == "__main__":  # pragma: no cover
    main()
