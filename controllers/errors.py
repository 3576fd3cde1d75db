"""The toolkit's exception hierarchy: one root, leaves that also subclass a builtin.

Messages state the rule, the value (``name=value``) and the fix, e.g.
``highway.toml: [ccc] kappa = -0.8: must be > 0 (range-policy gradient, 1/s)``.
The CLI turns every :class:`CbfcertError` into a message and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "CbfcertError",
    "ConfigError",
    "FormulaError",
    "UnknownNameError",
    "CertificateError",
    "ScenarioError",
    "RouteError",
    "SolverError",
    "OutputError",
]


class CbfcertError(Exception):
    """Root of every error the toolkit raises on purpose."""

    def with_context(self, prefix: str) -> "CbfcertError":
        """Return a copy of this error whose message starts with ``prefix`` (a file, a key)."""
        new = type(self).__new__(type(self))
        Exception.__init__(new, f"{prefix}: {self}")
        new.__dict__.update(self.__dict__)
        return new

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0]) if self.args else ""


class ConfigError(CbfcertError, ValueError):
    """A parameter file or parameter value breaks a rule (wrong key, type, unit or range)."""


class FormulaError(ConfigError):
    """A user formula (``expression`` critical distance) is not in the whitelisted grammar."""


class UnknownNameError(CbfcertError, KeyError):
    """A registry lookup (critical-distance model, variant, ...) found no such name."""


class CertificateError(CbfcertError, ValueError):
    """A certificate or result file is malformed, tampered with, or does not re-check."""


class ScenarioError(ConfigError):
    """A closed-loop scenario file breaks the documented format."""


class RouteError(ConfigError):
    """A route file (CSV) breaks the documented format."""


class SolverError(CbfcertError, RuntimeError):
    """A numerical solver failed in a way that leaves no result to report."""


class OutputError(CbfcertError, OSError):
    """An output location (``--out``, a result file) cannot be created or written.

    Raised before any computation starts, so no work is lost.
    """
