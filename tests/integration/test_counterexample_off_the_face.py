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
