"""Verification layer: parameter files, the domain, Assumption 1, the CBF certificate.

Public API (one ``from .x import Y as Y`` line per name; modules append below).

The names are imported lazily (PEP 562): ``import verify.checker`` (the trusted checker of
``verify-certificate``) must not pull in the optimisers and plotting that other parts use.
"""

from __future__ import annotations

import importlib

_API = {
    "Assumption1Result": "assumption1",
    "Assumption1Verdict": "assumption1",
    "check_assumption1": "assumption1",
    "Config": "config",
    "PCCSettings": "config",
    "config_to_dict": "config",
    "config_to_toml": "config",
    "config_with": "config",
    "config_document": "config",
    "config_from_document": "config",
    "load_config": "config",
    "parse_config": "config",
    "Domain": "domain",
    "Piece": "pieces",
    "PieceSet": "pieces",
    "build_pieces": "pieces",
    "CertificationResult": "engine",
    "Verdict": "engine",
    "certify": "engine",
    "Counterexample": "falsifier",
    "exact_margin": "falsifier",
    "falsify": "falsifier",
    "margin_numpy": "falsifier",
    "certificate_from_result": "certificate",
    "load_certificate": "certificate",
    "verify_certificate": "checker",
    "write_certificate": "certificate",
    "chart_data": "stability",
    "max_gain": "stability",
    "plant_stable": "stability",
    "string_stable": "stability",
    "run_sweep": "sweep",
    "SweepAxis": "sweep_axes",
    "config_at": "sweep_axes",
    "sweep_keys": "sweep_axes",
    "AxisStructure": "envelope",
    "EnvelopeResult": "envelope",
    "certified_envelope": "envelope",
    "RepairResult": "repair",
    "nearest_repair": "repair",
    "tightest_rho": "synthesis",
    "ShippedFile": "shipped",
    "resolve_parameter_file": "shipped",
    "shipped_files": "shipped",
}

__all__ = sorted(_API)


def __getattr__(name: str):
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'verify' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
