"""A prover candidate on the face ``v1 = v1_min`` with ``a1 < 0`` is not a state of D (the lead
cannot keep braking at its least speed), but the states just inside are: the engine tries them
exactly (verify.engine, ``_confirm_off_the_face``).

The instance: the touching-zero controller with the IDM gap ``rho = s0 + T v + v (v - v1)/(2c)``
at ``T = 49423/32768`` (just below its threshold). Its only violations are next to
``v1 = 0, v ~ 0, b = 0`` with margin about ``-5e-9`` m/s at ``v1 = 1e-9``: before, the candidate
at ``v1 = 0`` did not confirm and the verdict was ``inconclusive``, with either search.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from verify.certificate import certificate_from_result
from verify.checker import verify_certificate
from verify.config import parse_config
from verify.engine import Verdict, certify
from verify.margin import exact_margin

ROOT = Path(__file__).resolve().parents[2]

_RHO = '''name = "idm_near_threshold"
[rho]
model = "expression"
formula = "s0 + T*v + v*(v - v1)/(2*c)"
[rho.params]
s0 = 2.0
T = "49423/32768"
c = "215/8"
'''


def _controller() -> str:
    text = (ROOT / "examples" / "touching_zero.toml").read_text()
    # the controller tables of the example, with this rho (the example's own [rho] dropped)
    keep, skip = [], False
    for line in text.splitlines():
        if line.startswith("name ="):
            continue
        if line.startswith("["):
            skip = line.strip().startswith("[rho")
        if not skip:
            keep.append(line)
    return "\n".join(keep) + "\n"


@pytest.fixture(scope="module")
def cfg():
    return parse_config(_RHO + _controller(), source="<idm near threshold>")


@pytest.mark.parametrize("worst", [False, True])
def test_the_violation_next_to_the_face_is_found(cfg, worst):
    res = certify(cfg, time_budget=60, worst_counterexample=worst)
    assert res.verdict is Verdict.FALSIFIED, (res.verdict, res.notes)
    cx = res.counterexample
    dom = cfg.domain
    # a state of D: inside the v1 range where a1 < 0 is allowed, and its margin exactly < 0
    assert dom.v1[0] < cx.v1 <= dom.v1[1] and dom.a1[0] <= cx.a1 <= dom.a1[1]
    again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
    assert again is not None and again.margin < 0
    assert verify_certificate(certificate_from_result(res), coverage_samples=40).ok


#: domains that move the face or squeeze the room next to it: v1 starting above 0 (the violation
#: is then outside D), a v1 range narrower than the largest offset tried (10^-3), a closing bound
#: of 10^-3, no lead acceleration
_DOMAINS = {
    "v1 from 1/10000": ("v1 = [0.0, 32.0]", 'v1 = ["1/10000", 32.0]'),
    "v1 in [0, 1/2000]": ("v1 = [0.0, 32.0]", 'v1 = [0.0, "1/2000"]'),
    "closing 1/1000": ("closing_max = 2.0", 'closing_max = "1/1000"'),
    "a1 up to 0": ("a1 = [-3.0, 2.0]", "a1 = [-3.0, 0.0]"),
}


@pytest.mark.parametrize("name", list(_DOMAINS))
def test_states_off_the_face_stay_in_the_domain(cfg, name):
    """Attack: the offset must never carry a counterexample out of D. Checked here from the
    domain's definition (docs/verification.md#the-domain-d), not through exact_margin, and the
    verdict against Z3's where Z3 decides."""
    old, new = _DOMAINS[name]
    text = cfg.source_text
    assert old in text, old
    c = parse_config(text.replace(old, new), source=f"<idm {name}>")
    res = certify(c, time_budget=60)
    dom = c.domain
    if res.verdict is Verdict.FALSIFIED:
        cx = res.counterexample
        assert dom.v[0] <= cx.v <= dom.v[1] and dom.v1[0] <= cx.v1 <= dom.v1[1]
        assert dom.a1[0] <= cx.a1 <= dom.a1[1]
        assert dom.closing_max is None or abs(cx.v - cx.v1) <= dom.closing_max
        assert not (cx.v1 == dom.v1[0] and cx.a1 < 0) and not (cx.v1 == dom.v1[1] and cx.a1 > 0)
        assert cx.h >= 0 and cx.margin < 0
        assert verify_certificate(certificate_from_result(res), coverage_samples=40).ok
    z3 = pytest.importorskip("z3")  # noqa: F841
    from verify.z3_check import decide_config_z3

    z3_verdict, _ = decide_config_z3(c, timeout_s=30)
    if z3_verdict in ("certified", "falsified") and res.verdict in (Verdict.CERTIFIED, Verdict.FALSIFIED):
        assert z3_verdict == res.verdict.value, (name, z3_verdict, res.verdict)
