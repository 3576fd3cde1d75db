"""CLI commands, one module each; a module-level ``command`` is picked up by :mod:`verify.cli`.

A command returns its exit code (int) from its callback; ``standalone_mode=False`` makes
click hand it back to :func:`verify.cli.main`.
"""
