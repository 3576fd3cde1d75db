"""Review (round 5, issue 14): the float multiplier leaves of the new Bernstein search.

``finalize_tree`` turns the float ``LM`` leaves of the margin simplex / LP into exact ``L``
leaves. A float solver can return a non-finite multiplier; that must be a
:class:`CertificateError` (the prover then refines or reports the piece undecided), never an
``OverflowError`` / ``ValueError`` traceback from ``Fraction(inf)`` / ``Fraction(nan)``.
"""

from __future__ import annotations

import math

import pytest

from controllers.errors import CertificateError
from verify.bernstein import BernsteinTree, finalize_tree
from verify.config import load_config
from verify.pieces import build_pieces
from verify.recheck import unit_polys


@pytest.fixture(scope="module")
def piece_polys():
    pcs = [pc for pc in build_pieces(load_config("touching_zero")).pieces if len(pc.constraints) >= 2]
    return unit_polys(pcs[0])


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_non_finite_float_multiplier_is_a_certificate_error(piece_polys, bad):
    up, ugs = piece_polys
    with pytest.raises(CertificateError, match="not finite"):
        finalize_tree(BernsteinTree([("LM", ((0, bad), (1, 0.5)))]), up, ugs)


def test_a_finite_but_useless_float_multiplier_is_a_certificate_error(piece_polys):
    up, ugs = piece_polys
    with pytest.raises(CertificateError):
        finalize_tree(BernsteinTree([("LM", ((0, 1e308), (1, 0.5)))]), up, ugs)
