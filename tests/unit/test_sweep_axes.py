"""Sweep axes over the parameter file's tables (verify.sweep_axes): keys, values, edits."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from controllers.errors import ConfigError
from tests.configs import molnar_text
from verify.config import config_document, load_config, parse_config, schema_kinds
from verify.sweep_axes import ALIASES, check_axes, config_at, parse_axis, resolve_key, sweep_keys

TRACK = load_config("track")
MOLNAR = parse_config(molnar_text(), source="molnar")
EXPRESSION = parse_config(molnar_text().replace('model = "time-headway"\nd0 = 1\nT = "5/3"',
                                                'model = "expression"\nformula = "d0 + kappa*v"\n'
                                                '[rho.params]\nd0 = 1\nkappa = 2'), source="expression")


def _get(doc: dict, key: str):
    parts = key.split(".")
    end = parts.pop() if parts[-1] in ("lo", "hi") and len(parts) >= 3 else None
    for p in parts[:-1]:
        doc = doc.get(p) or {}
    x = doc.get(parts[-1])
    if end is not None:
        x = x[0 if end == "lo" else 1]
    return x


def _flat(doc: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in doc.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_every_table_of_the_schema_is_sweepable():
    keys = sweep_keys(TRACK)
    for section, entries in schema_kinds().items():
        for key, kind in entries.items():
            if section == "rho":
                continue
            if kind == "range":
                assert f"{section}.{key}.lo" in keys and f"{section}.{key}.hi" in keys
            else:
                assert f"{section}.{key}" in keys, f"{section}.{key}"
    # the configuration's own rho parameters, the model name and the CCC variant
    assert {"rho.tau", "rho.d0", "rho.a_e", "rho.a_l", "rho.model", "ccc.variant"} <= set(keys)
    assert keys["ccc.variant"] == "text" and keys["limits.max_power"] == "limit"


@pytest.mark.parametrize("text, key", [
    ("T", "rho.T"), ("rho.T", "rho.T"), ("variant", "ccc.variant"), ("max_accel", "limits.max_accel"),
    ("closing_max", "domain.closing_max"), ("v.lo", "domain.v.lo"), ("v1.hi", "domain.v1.hi"),
    ("u_low", "limits.max_decel"), ("u_up", "limits.max_accel"), ("gamma", "cbf.gamma"), (" kappa ", "ccc.kappa"),
])
def test_bare_keys_resolve_when_unique(text, key):
    assert resolve_key(MOLNAR, text)[0] == key


def test_ambiguous_whole_range_and_unknown_keys_are_refused_with_the_rule():
    with pytest.raises(ConfigError, match=r"ambiguous key .*ccc\.kappa, rho\.params\.kappa"):
        resolve_key(EXPRESSION, "kappa")
    assert resolve_key(EXPRESSION, "rho.params.kappa")[0] == "rho.params.kappa"
    with pytest.raises(ConfigError, match=r"domain\.v is a range \[lo, hi\]; sweep one end"):
        resolve_key(MOLNAR, "v")
    with pytest.raises(ConfigError, match=r"unknown parameter; did you mean 'kappa'"):
        resolve_key(MOLNAR, "kapa")
    with pytest.raises(ConfigError, match=r"rho\.T=\.\.\.: unknown parameter"):
        resolve_key(TRACK, "rho.T")  # the braking model has no time headway


def test_value_forms():
    ax = parse_axis(MOLNAR, "T=1:3:5")
    assert ax.key == "rho.T" and ax.values == tuple(Fraction(k, 2) for k in range(2, 7))
    assert parse_axis(MOLNAR, "variant=plain,molnar").values == ("plain", "molnar")
    assert parse_axis(MOLNAR, "max_power=93000,inf").values == (Fraction(93000), "inf")
    assert parse_axis(MOLNAR, "kappa=0.6").values == (Fraction(3, 5),)
    for bad, rule in [("variant=a:b:2", "takes words"), ("T=1:3", "lo:hi:n"), ("T=1:3:0", ">= 1"),
                      ("T=1,1", "repeated"), ("T=", "no values"), ("T", "missing '='"),
                      ("kappa=inf", "kappa"), ("T=1,,2", "empty value")]:
        with pytest.raises(ConfigError, match=rule):
            parse_axis(MOLNAR, bad)


def test_values_are_checked_against_the_file_rules_before_any_work():
    with pytest.raises(ConfigError, match=r"--over ccc\.kappa=-1: .*\[ccc\] kappa = -1: must be > 0"):
        check_axes(MOLNAR, [parse_axis(MOLNAR, "kappa=0.5,-1")])
    with pytest.raises(ConfigError, match=r"--over ccc\.variant=fast: .*variant"):
        check_axes(MOLNAR, [parse_axis(MOLNAR, "variant=plain,fast")])
    # two range ends that cross at one grid point only
    with pytest.raises(ConfigError, match=r"the grid point domain\.v\.lo=10, domain\.v\.hi=5"):
        check_axes(MOLNAR, [parse_axis(MOLNAR, "v.lo=0,10"), parse_axis(MOLNAR, "v.hi=5,15")])


def test_variant_switch_brings_and_drops_the_taper_length():
    tapered = config_at(MOLNAR, {"ccc.variant": "tapered"})
    assert tapered.ccc.variant.value == "tapered" and tapered.ccc.delta is not None
    plain = config_at(TRACK, {"ccc.variant": "plain"})
    assert plain.ccc.variant.value == "plain" and "delta" not in config_document(plain)["ccc"]


def test_inf_lifts_a_limit():
    assert config_at(TRACK, {"limits.max_power": "inf"}).limits.max_power is None
    assert config_at(TRACK, {"domain.closing_max": "inf"}).domain.closing_max is None


_NUMERIC = sorted(k for k, kind in sweep_keys(MOLNAR).items() if kind in ("number", "limit"))


@given(key=st.sampled_from(_NUMERIC), num=st.integers(1, 400), den=st.integers(1, 40))
def test_config_at_sets_exactly_that_entry(key, num, den):
    """Defining property: the edited configuration has the value at the key and every other
    entry of the document unchanged (or the file's rules refuse the value); entries the file
    did not have (an optional table such as [pcc] created by the edit) take their defaults."""
    value = Fraction(num, den)
    try:
        cfg = config_at(MOLNAR, {key: value})
    except ConfigError:
        assume(False)
    before, after = _flat(config_document(MOLNAR)), _flat(config_document(cfg))
    got = _get(config_document(cfg), key)
    assert got == value
    changed = {k for k in set(before) | set(after) if before.get(k, math.nan) != after.get(k, math.nan)}
    table_key = key[:-3] if key.endswith((".lo", ".hi")) and key.count(".") >= 2 else key
    assert changed & set(before) <= {table_key}


@given(st.sampled_from(_NUMERIC))
def test_setting_the_current_value_changes_nothing(key):
    current = _get(config_document(MOLNAR), key)
    assume(current is not None and not (isinstance(current, float) and math.isinf(current)))
    assert config_at(MOLNAR, {key: current}).sha256 == config_at(MOLNAR, {}).sha256


def test_aliases_name_existing_entries():
    keys = sweep_keys(TRACK)
    assert all(target in keys for target in ALIASES.values())
