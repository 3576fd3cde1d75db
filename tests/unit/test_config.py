"""The TOML parameter file: presets, every error class, canonical round trip (verify/config.py)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from fractions import Fraction
from pathlib import Path

import pytest

from controllers.ccc import CCCVariant
from controllers.errors import ConfigError
from controllers.presets import preset_path
from controllers.vehicle import VehicleParams
from verify.config import (
    Config,
    PCCSettings,
    config_to_dict,
    config_to_toml,
    config_with,
    load_config,
    parse_config,
)
from verify.domain import Domain

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "examples" / "touching_zero.toml").read_text()


def _bad(text: str, tmp_path: Path, name: str = "bad.toml") -> str:
    """Load ``text`` from a file ``name``; return the ConfigError message."""
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msg = str(info.value)
    assert msg.startswith(str(p) + ": "), msg  # names the file first
    assert "\n" not in msg  # one paragraph
    return msg


def _edit(old: str, new: str, text: str = GOOD) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ---------------------------------------------------------------------------------------
# presets and a good file
# ---------------------------------------------------------------------------------------
def test_highway_preset_loads_exactly() -> None:
    path = preset_path("highway")
    cfg = load_config(path)
    assert cfg.name == "highway"
    assert cfg.path == path
    assert cfg.source_text == path.read_text()
    assert cfg.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert cfg.ccc.variant is CCCVariant.TAPERED
    assert (cfg.ccc.h_st, cfg.ccc.kappa, cfg.ccc.alpha, cfg.ccc.beta) == (
        5, Fraction(4, 5), Fraction(1, 5), Fraction(1, 2))
    assert (cfg.ccc.alpha_cc, cfg.ccc.delta, cfg.ccc.v_max) == (Fraction(7, 10), 20, 32)
    assert (cfg.limits.u_low, cfg.limits.u_up, cfg.limits.max_power) == (3, 2, 93000)
    assert cfg.limits.effective_mass == cfg.vehicle.effective_mass == 9157
    assert cfg.vehicle == VehicleParams()
    assert cfg.gamma == Fraction(1, 2)
    assert isinstance(cfg.domain, Domain) and cfg.domain.v == (0, 32)
    assert cfg.rho.name == "braking"
    assert isinstance(cfg.pcc, PCCSettings) and cfg.pcc.v_min == 25


def test_track_preset_loads_exactly() -> None:
    cfg = load_config(preset_path("track"))
    assert cfg.name == "track"
    assert cfg.ccc.kappa == Fraction(3, 5) and cfg.ccc.alpha_cc == Fraction(9, 10)
    assert cfg.limits.u_low == 4
    assert cfg.pcc is not None and cfg.pcc.v_min == Fraction(5, 2)
    assert cfg.domain.a1 == (-4, 2)


def test_good_example_defaults_and_inf() -> None:
    cfg = parse_config(GOOD, source="touching_zero.toml")
    assert cfg.path is None and cfg.pcc is None
    assert cfg.vehicle == VehicleParams()  # [vehicle] absent: the paper's truck
    assert cfg.domain.closing_max == 2
    assert cfg.rho.params() == {"d0": 2, "T": Fraction(9, 4)}
    text = _edit("max_power = 93000.0", "max_power = inf")
    text = _edit("closing_max = 2.0", "closing_max = inf", text)
    cfg = parse_config(text)
    assert cfg.limits.max_power is None and cfg.domain.closing_max is None


def test_exact_rational_strings_are_numbers() -> None:
    cfg = parse_config(_edit("kappa = 0.4 ", 'kappa = "2/5"'))
    assert cfg.ccc.kappa == Fraction(2, 5)
    cfg = parse_config(_edit("v = [0.0, 32.0]", 'v = ["1/3", 32]'))
    assert cfg.domain.v == (Fraction(1, 3), 32)


def test_name_defaults_to_file_stem(tmp_path: Path) -> None:
    p = tmp_path / "my_problem.toml"
    p.write_text(_edit('name = "touching_zero"', ""))
    assert load_config(p).name == "my_problem"


# ---------------------------------------------------------------------------------------
# errors: file, [section] key, value, rule, fix
# ---------------------------------------------------------------------------------------
def test_negative_mass_message_exact(tmp_path: Path) -> None:
    msg = _bad("[vehicle]\nmass = -9000.0\n" + GOOD[GOOD.index("[limits]"):], tmp_path)
    assert msg == f"{tmp_path / 'bad.toml'}: [vehicle] mass = -9000.0: must be > 0 (truck mass m, kg)"


BAD_CASES = [
    # (id, old, new, expected fragments)
    ("syntax", "kappa = 0.4 ", "kappa 0.4 ", ["TOML syntax error", "line 14", "column"]),
    ("unknown-section", "[cbf]", "[cbff]", ["[cbff]: unknown section", "did you mean 'cbf'"]),
    ("unknown-key", "kappa = 0.4 ", "kapa = 0.4 ",
     ["[ccc] kapa = 0.4: unknown key", "did you mean 'kappa'"]),
    ("key-in-wrong-section", "beta = 0.3 ", "beta = 0.3\ngamma = 0.5 ",
     ["[ccc] gamma = 0.5: unknown key", "gamma belongs in [cbf]"]),
    ("top-level-key", 'name = "touching_zero"', 'name = "x"\ngamma = 0.5',
     ["gamma = 0.5: unknown top-level key", "belongs in [cbf]"]),
    ("missing-key", "kappa = 0.4 ", "",
     ["[ccc] kappa: missing required key", "range-policy gradient", "add e.g. kappa = "]),
    ("missing-section", "[cbf]\ngamma = 0.5 ", "",
     ["[cbf]: missing required section", "gamma = 0.5"]),
    ("string-for-number", "kappa = 0.4 ", 'kappa = "0.4" ',
     ['[ccc] kappa = "0.4": must be a number', "not a string"]),
    ("bool-for-number", "alpha = 0.4 ", "alpha = true ",
     ["[ccc] alpha = true: must be a number", "not a boolean"]),
    ("range-wrong-length", "v = [0.0, 32.0]", "v = [0.0]",
     ["[domain] v = [0.0]: must be a range [lo, hi]"]),
    ("range-not-list", "v1 = [0.0, 32.0]", "v1 = 32.0",
     ["[domain] v1 = 32.0: must be a range [lo, hi]"]),
    ("empty-range", "v = [0.0, 32.0]", "v = [32.0, 0.0]",
     ["[domain] v = [32.0, 0.0]: empty range", "lo < hi"]),
    ("point-range", "v1 = [0.0, 32.0]", "v1 = [3.0, 3.0]", ["[domain] v1 = [3.0, 3.0]: empty range"]),
    ("negative-speed", "v = [0.0, 32.0]", "v = [-1.0, 32.0]",
     ["[domain] v = [-1.0, 32.0]: lower end must be >= 0"]),
    ("a1-without-0", "a1 = [-3.0, 2.0]", "a1 = [0.5, 2.0]",
     ["[domain] a1 = [0.5, 2.0]: must contain 0", "a1_min <= 0 <= a1_max"]),
    ("closing-nonpositive", "closing_max = 2.0", "closing_max = 0.0",
     ["[domain] closing_max = 0.0: must be > 0"]),
    ("inf-where-not-allowed", "kappa = 0.4 ", "kappa = inf ",
     ["[ccc] kappa = inf: must be a finite number"]),
    ("nan", "max_accel = 2.0", "max_accel = nan", ["[limits] max_accel = nan", "finite"]),
    ("negative-limit", "max_decel = 3.0", "max_decel = -3.0",
     ["[limits] max_decel = -3.0: must be > 0", "use inf for no limit"]),
    ("h_st-negative", "h_st = 5.0 ", "h_st = -1.0 ", ["[ccc] h_st = -1.0: must be >= 0",
                                                      "stopping distance"]),
    ("kappa-zero", "kappa = 0.4 ", "kappa = 0.0 ", ["[ccc] kappa = 0.0: must be > 0"]),
    ("gamma-zero", "gamma = 0.5", "gamma = 0.0", ["[cbf] gamma = 0.0: must be > 0"]),
    ("variant-typo", 'variant = "tapered"', 'variant = "tapred"',
     ['[ccc] variant = "tapred": must be one of', "did you mean 'tapered'"]),
    ("delta-for-plain", 'variant = "tapered"', 'variant = "plain"',
     ["[ccc] delta = 20.0: only used by variant = \"tapered\"", "remove it"]),
    ("tapered-needs-delta", "delta = 20.0 ", "", ["[ccc] delta: missing required key"]),
    ("unknown-model", 'model = "time-headway"', 'model = "time-headwy"',
     ["[rho] model = 'time-headwy'", "did you mean 'time-headway'"]),
    ("model-not-string", 'model = "time-headway"', "model = 3", ["[rho] model = 3: must be a string"]),
    ("rho-missing-model", 'model = "time-headway"', "", ["[rho] model: missing required key"]),
    ("rho-bad-param", "T = 2.25 ", "T = -2.25 ", ["[rho]", "T = -2.25", "must be > 0"]),
    ("effective-mass-below-mass", "[limits]", "[vehicle]\neffective_mass = 8000.0\n\n[limits]",
     ["[vehicle] effective_mass", "must be >= mass"]),
    ("section-not-table", 'name = "touching_zero"', 'name = "x"\nvehicle = 0.5',
     ["vehicle = 0.5: must be a table"]),
    ("section-name-as-key", "[cbf]\ngamma = 0.5 ", "cbf = 0.5\n",
     ["[domain] cbf = 0.5: unknown key", "[cbf] is a section"]),
    ("name-not-string", 'name = "touching_zero"', "name = 3", ["name = 3: must be a string"]),
]


@pytest.mark.parametrize("old,new,fragments", [c[1:] for c in BAD_CASES],
                         ids=[c[0] for c in BAD_CASES])
def test_bad_input_messages(tmp_path: Path, old: str, new: str, fragments: list[str]) -> None:
    msg = _bad(_edit(old, new), tmp_path)
    for frag in fragments:
        assert frag in msg, (frag, msg)


def test_unreadable_files(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read the parameter file"):
        load_config(missing)
    with pytest.raises(ConfigError, match="is a directory"):
        load_config(tmp_path)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ConfigError, match=r"bin\.toml: not UTF-8"):
        load_config(binary)


def test_parse_config_names_its_source() -> None:
    with pytest.raises(ConfigError, match=r"^inline\.toml: \[cbf\] gamma = -1"):
        parse_config(_edit("gamma = 0.5", "gamma = -1"), source="inline.toml")


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "examples" / "bad").glob("*.toml")))
def test_shipped_bad_examples_raise(name: str) -> None:
    path = ROOT / "examples" / "bad" / name
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith(str(path))


def test_hostile_formula_is_rejected_not_run(capfd: pytest.CaptureFixture[str]) -> None:
    path = ROOT / "examples" / "bad" / "hostile_formula.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    out, err = capfd.readouterr()
    assert "pwned" not in out + err  # nothing ran (the message is not printed here)
    assert "[rho]" in str(info.value)


# ---------------------------------------------------------------------------------------
# canonical writer, overrides, JSON
# ---------------------------------------------------------------------------------------
def _same_problem(a: Config, b: Config) -> bool:
    keep = ("name", "vehicle", "limits", "ccc", "rho", "domain", "gamma", "pcc")
    return all(getattr(a, k) == getattr(b, k) for k in keep)


@pytest.mark.parametrize("which", ["highway", "track", "touching_zero"])
def test_canonical_text_round_trips(which: str) -> None:
    cfg = (parse_config(GOOD) if which == "touching_zero" else load_config(preset_path(which)))
    text = config_to_toml(cfg)
    again = parse_config(text)
    assert _same_problem(again, cfg)
    assert config_to_toml(again) == text  # canonical: a fixed point
    # config_with without overrides: the canonical form, equal after another round trip
    same = config_with(cfg)
    assert same.source_text == text and same.path is None
    assert parse_config(same.source_text) == same
    assert same.sha256 == hashlib.sha256(text.encode()).hexdigest()


@pytest.mark.parametrize("value", [Fraction(1, 3), 0.35, Fraction(123456789, 10**12),
                                   Fraction(10**20 + 1, 10**20), 7, 1e-7])
def test_config_with_keeps_values_exact(value: object) -> None:
    cfg = load_config(preset_path("highway"))
    new = config_with(cfg, alpha=value, gamma=value)
    expected = Fraction(repr(value)) if isinstance(value, float) else Fraction(value)
    assert new.ccc.alpha == expected and new.gamma == expected
    assert parse_config(new.source_text) == new  # parse(serialise(cfg)) equals cfg
    assert new.ccc.kappa == cfg.ccc.kappa and new.rho == cfg.rho


def test_config_with_many_overrides() -> None:
    cfg = load_config(preset_path("track"))
    new = config_with(cfg, kappa=0.5, h_st=Fraction(6), beta=0.25, alpha_cc=1, delta=10,
                      u_low=5, max_accel=None, max_power=float("inf"), v=(1, 14),
                      closing_max=3, name="track-variant")
    assert (new.ccc.kappa, new.ccc.h_st, new.ccc.beta) == (Fraction(1, 2), 6, Fraction(1, 4))
    assert (new.limits.u_low, new.limits.u_up, new.limits.max_power) == (5, None, None)
    assert new.domain.v == (1, 14) and new.domain.closing_max == 3
    assert new.name == "track-variant" and new.path is None
    assert "max_accel = inf" in new.source_text
    assert parse_config(new.source_text) == new


def test_config_with_variant_and_rho() -> None:
    cfg = load_config(preset_path("highway"))
    plain = config_with(cfg, variant="plain")
    assert plain.ccc.variant is CCCVariant.PLAIN and "delta" not in plain.source_text
    back = config_with(plain, variant=CCCVariant.TAPERED, delta=20)
    assert back.ccc == cfg.ccc
    other = parse_config(GOOD).rho
    swapped = config_with(cfg, rho=other)
    assert swapped.rho == other and parse_config(swapped.source_text) == swapped


def test_config_with_errors() -> None:
    cfg = load_config(preset_path("highway"))
    with pytest.raises(ConfigError, match=r"unknown parameter; did you mean 'kappa'"):
        config_with(cfg, kapa=0.5)
    with pytest.raises(ConfigError, match=r"\[ccc\] alpha = -1: must be >= 0"):
        config_with(cfg, alpha=-1)
    with pytest.raises(ConfigError, match=r"rho = .*must be a critical-distance model"):
        config_with(cfg, rho="braking")


def test_config_to_dict_is_exact_json() -> None:
    cfg = parse_config(_edit("max_power = 93000.0", "max_power = inf"))
    d = config_to_dict(cfg)
    json.dumps(d)  # JSON-able
    assert d["ccc"]["kappa"] == "2/5" and d["rho"]["T"] == "9/4" and d["cbf"]["gamma"] == "1/2"
    assert d["limits"]["max_power"] is None and d["limits"]["max_decel"] == "3"
    assert d["domain"]["v"] == ["0", "32"] and d["domain"]["closing_max"] == "2"
    assert d["rho"]["model"] == "time-headway" and d["sha256"] == cfg.sha256
    assert d["pcc"] is None


def test_config_rejects_inconsistent_hash() -> None:
    cfg = parse_config(GOOD)
    with pytest.raises(ConfigError, match="does not match source_text"):
        dataclasses.replace(cfg, source_text=GOOD + "\n")


def test_domain_contains_and_rules() -> None:
    dom = Domain(v=(0, 32), v1=(0, 32), a1=(-3, 2), closing_max=2)
    assert dom.contains(10, 11) and not dom.contains(10, 13) and not dom.contains(33, 32)
    assert Domain(v=[0.0, 1.0], v1=[0.0, 1.0], a1=[0.0, 1.0], closing_max=math.inf).closing_max is None
    with pytest.raises(ConfigError, match="a1 = .*must contain 0"):
        Domain(v=(0, 1), v1=(0, 1), a1=(1, 2))
