"""Region certificates: a certified convex polygon of CCC gains, re-checkable from the file.

``region.json`` (``"kind": "region"``, schema ``cbfcert-region`` v1.0) holds the base
configuration verbatim with its SHA-256, the two axes and their box, the inner polygon's
vertices as exact rationals with each vertex's full engine certificate
(:func:`verify.certificate.certificate_from_result`), the convexity argument in words, the
cuts that bound the outer polygon with their exact counterexample states, both polygons and
areas, the tightness, and a SHA-256 ``digest`` of its canonical JSON.

:func:`verify_region_certificate` uses no solver: it re-verifies every vertex certificate
(:func:`verify.certificate.verify_certificate`), checks that each vertex certificate's
configuration is exactly ``config_with(base, axis_1=x, axis_2=y)``, that the inner polygon
is exactly the convex hull of the certified vertices, re-derives every cut from its state
and re-evaluates its witness's margin exactly, recomputes the outer polygon, the areas and
the tightness, and re-checks the reason of an empty region.
"""

from __future__ import annotations

import copy
import hashlib
from fractions import Fraction

from controllers.errors import CbfcertError
from controllers.exact import fraction_str, parse_fraction

from .certificate import canonical_digest, document_header
from .checker import VerificationReport, differences, verify_certificate
from .regions import (
    CONVEXITY_WORDS,
    RegionResult,
    check_convexity,
    convex_hull,
    gains_config,
    outer_polygon,
    parse_axes,
    polygon_area,
    polygon_points,
    region_box,
    state_cuts,
)

__all__ = ["REGION_SCHEMA", "REGION_SCHEMA_VERSION", "region_certificate", "verify_region_certificate"]

REGION_SCHEMA = "cbfcert-region"
REGION_SCHEMA_VERSION = "1.0"

_STATE_KEYS = ("h", "v", "v1", "a1")


def _pt(axes, p) -> dict:
    return {axes[0]: fraction_str(p[0]), axes[1]: fraction_str(p[1])}


def _claim_words(result: RegionResult) -> str:
    return _claim_words_for(result.config, result.axes, result.box)


def _claim_words_for(config, ax, box) -> str:
    (x0, x1), (y0, y1) = box
    fixed = ", ".join(f"{k} = {fraction_str(v)}" for k, v in _fixed(config, ax).items())
    if not config.implementation.is_ideal:
        # every vertex certifies the robust condition (R); (R) is convex in the gains like the
        # ideal condition (docs/implementation.md#regions-sweeps-envelopes-the-largest-lag) and
        # implies it, so the ideal cuts still bound every gain pair satisfying (R)
        im = ", ".join(f"{k} = {fraction_str(v)}" for k, v in config.implementation.as_mapping().items())
        return (
            f"Every gain pair ({ax[0]}, {ax[1]}) in the inner polygon (the convex hull of the listed vertices) makes "
            f"the saturated {config.ccc.variant.value} CCC of the embedded configuration ({fixed}) satisfy the robust "
            f"CBF condition (R) of its implementation ({im}; docs/implementation.md), so C ∩ D is invariant relative "
            "to D along the implemented closed loop, under the implementation's assumptions. Every gain pair of the "
            f"box {ax[0]} in [{fraction_str(x0)}, {fraction_str(x1)}], {ax[1]} in [{fraction_str(y0)}, "
            f"{fraction_str(y1)}] that satisfies (R), or the ideal CBF condition, lies in the outer polygon (the box "
            "cut by the listed half-planes, each implied by one admissible state of the ideal condition).")
    return (
        f"Every gain pair ({ax[0]}, {ax[1]}) in the inner polygon (the convex hull of the listed "
        f"vertices) makes the saturated {config.ccc.variant.value} CCC of the embedded configuration "
        f"({fixed}) satisfy the CBF condition on C ∩ D, so C ∩ D is invariant relative to D (h >= rho holds "
        f"while the state stays in D). Every safe gain pair of the box {ax[0]} in [{fraction_str(x0)}, {fraction_str(x1)}], "
        f"{ax[1]} in [{fraction_str(y0)}, {fraction_str(y1)}] lies in the outer polygon (the box cut by the "
        "listed half-planes, each implied by one admissible state)."
    )


def _fixed(config, axes) -> dict:
    ccc = config.ccc
    vals = {"alpha": ccc.alpha, "beta": ccc.beta, "alpha_cc": ccc.alpha_cc, "gamma": config.gamma}
    return {k: v for k, v in vals.items() if k not in axes}


def region_certificate(result: RegionResult, *, command: str = "") -> dict:
    """The JSON document of a :class:`verify.regions.RegionResult`."""
    cfg, axes = result.config, result.axes
    doc = {
        **document_header(REGION_SCHEMA, REGION_SCHEMA_VERSION, "region", cfg, command),
        "axes": list(axes),
        "box": {axes[i]: [fraction_str(result.box[i][0]), fraction_str(result.box[i][1])] for i in (0, 1)},
        "fixed": {k: fraction_str(v) for k, v in _fixed(cfg, axes).items()},
        "status": result.status.value,
        "verdict": result.status.value,
        "claim": {"words": _claim_words(result), "convexity": CONVEXITY_WORDS},
        "empty_reason": result.empty_reason,
        "empty_state": None if result.empty_state is None else
        dict(zip(_STATE_KEYS, (fraction_str(x) for x in result.empty_state))),
        "inner": {
            "vertices": [_pt(axes, p) for p in result.inner],
            "area": fraction_str(result.inner_area),
            "area_float": float(result.inner_area),
            "words": "convex hull of the engine-certified vertices below (counter-clockwise)",
        },
        "vertices": [{
            "gains": _pt(axes, vx.point),
            "method": vx.method,
            "seconds": round(vx.seconds, 4),
            "certificate": vx.certificate,
        } for vx in result.vertices],
        "outer": {
            "vertices": [_pt(axes, p) for p in result.outer],
            "area": fraction_str(result.outer_area),
            "area_float": float(result.outer_area),
            "words": "the box intersected with the cuts' half-planes (counter-clockwise)",
        },
        "cuts": [{
            "state": dict(zip(_STATE_KEYS, (fraction_str(x) for x in ct.state))),
            "kind": ct.kind,
            "normal": [fraction_str(x) for x in ct.normal],
            "bound": fraction_str(ct.bound),
            "inequality": ct.inequality(axes),
            "witness": {"gains": _pt(axes, ct.witness), "margin": fraction_str(ct.witness_margin)},
            "source": ct.source,
        } for ct in result.cuts],
        "cut_words": _CUT_WORDS,
        "tightness": float(result.tightness),
        "tightness_exact": fraction_str(result.tightness),
        "falsified_gains": [_pt(axes, p) for p in result.falsified],
        "inconclusive_gains": [_pt(axes, p) for p in result.inconclusive],
        "certified_points": result.certified_points,
        "stats": result.stats,
        "seconds": round(result.seconds, 4),
        "notes": list(result.notes),
        "figures": ["region.png"],  # written next to region.json by `cbfcert region`
    }
    doc["digest"] = canonical_digest(doc)
    return doc


def _read_pt(axes, d) -> tuple[Fraction, Fraction]:
    return (parse_fraction(d[axes[0]], axes[0]), parse_fraction(d[axes[1]], axes[1]))


def verify_region_certificate(data: dict, *, recheck_vertices: bool = True) -> VerificationReport:
    """Re-check a region certificate exactly (no solver).

    Parameters
    ----------
    data : dict
        The loaded ``region.json``.
    recheck_vertices : bool
        Re-verify every embedded vertex certificate (the slow part; always on from the CLI).

    Returns
    -------
    VerificationReport
        ``.ok`` and ``.checks`` (name, ok, message).
    """
    from .config import parse_config
    from .margin import exact_margin

    rep = VerificationReport()
    ok = (data.get("schema") == REGION_SCHEMA and data.get("schema_version") == REGION_SCHEMA_VERSION
          and data.get("kind") == "region")
    rep.add("schema", ok, f"{REGION_SCHEMA} v{REGION_SCHEMA_VERSION}" if ok else
            f"not a {REGION_SCHEMA} v{REGION_SCHEMA_VERSION} document (schema {data.get('schema')!r}, "
            f"version {data.get('schema_version')!r}, kind {data.get('kind')!r})")
    if not ok:
        return rep
    dig = canonical_digest(data)
    rep.add("digest", dig == data.get("digest"), "file unchanged since it was written" if dig == data.get("digest")
            else f"the file was edited after it was written (digest {data.get('digest')!r} != {dig!r})")
    try:
        text = data["config"]["text"]
        sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
        rep.add("config-sha256", sha == data["config"]["sha256"],
                "embedded configuration matches its SHA-256" if sha == data["config"]["sha256"] else
                "embedded configuration text does not match its SHA-256 (a parameter was edited)")
        base = parse_config(text, source=f"{data['config'].get('name', 'region')} (embedded)")
        axes = parse_axes(data["axes"])
        box = region_box(axes, {a: tuple(parse_fraction(x, a) for x in data["box"][a]) for a in axes})
        check_convexity(base, axes)
        rep.add("convexity", True, "the axes and input limits satisfy the convexity argument (docs/regions.md#convexity)")
    except (CbfcertError, KeyError, TypeError) as err:
        rep.add("setup", False, f"configuration, axes or box unusable: {err}")
        return rep
    status = data.get("status")
    rep.add("status", status in ("non-empty", "empty", "undecided") and data.get("verdict") == status,
            f"status {status!r}" if data.get("verdict") == status else
            f"verdict {data.get('verdict')!r} differs from status {status!r}")

    # vertices: each engine-certified for exactly config_with(base, axes = vertex)
    verts = []
    bad = []
    try:
        for i, vx in enumerate(data.get("vertices", [])):
            p = _read_pt(axes, vx["gains"])
            verts.append(p)
            if not (box[0][0] <= p[0] <= box[0][1] and box[1][0] <= p[1] <= box[1][1]):
                bad.append(f"vertex {i} {vx['gains']} outside the box")
            cert = vx["certificate"]
            want = gains_config(base, axes, p)
            if cert.get("config", {}).get("text") != want.source_text:
                bad.append(f"vertex {i} {vx['gains']}: its certificate is for another configuration than "
                           f"config_with(base, {axes[0]}={fraction_str(p[0])}, {axes[1]}={fraction_str(p[1])})")
                continue
            if cert.get("verdict") != "certified":
                bad.append(f"vertex {i}: certificate verdict {cert.get('verdict')!r}, not 'certified'")
                continue
            if recheck_vertices:
                vr = verify_certificate(cert)
                if not vr.ok:
                    bad.append(f"vertex {i} {vx['gains']}: certificate fails " +
                               "; ".join(f"{n}: {m}" for n, m in vr.failures()[:2]))
    except (CbfcertError, KeyError, TypeError, ValueError) as err:
        bad.append(f"vertex unreadable: {err}")
    rep.add("vertex-certificates", not bad,
            f"{len(verts)} vertex certificates re-verified, each for config_with(base, {axes[0]}, {axes[1]} = vertex)"
            if not bad else "; ".join(bad[:3]))

    # the inner polygon is exactly the convex hull of the certified vertices
    try:
        inner = [_read_pt(axes, d) for d in data["inner"]["vertices"]]
        hull = convex_hull(verts)
        ok = inner == verts and hull == verts
        rep.add("inner-polygon", ok, f"inner polygon = the {len(verts)} certified vertices, strictly convex, ccw"
                if ok else "the inner polygon is not exactly the convex hull of the certified vertices "
                "(a vertex was added, removed, moved or reordered)")
        area = polygon_area(hull)
        ok = data["inner"]["area"] == fraction_str(area)
        rep.add("inner-area", ok, f"area {fraction_str(area)} recomputed" if ok else
                f"stored inner area {data['inner']['area']} != recomputed {fraction_str(area)}")
    except (CbfcertError, KeyError, TypeError) as err:
        rep.add("inner-polygon", False, f"inner polygon unreadable: {err}")
        return rep

    # cuts: re-derived from their states; witnesses' margins exact and negative
    lines = []
    bad = []
    try:
        for i, ct in enumerate(data.get("cuts", [])):
            st = tuple(parse_fraction(ct["state"][k], k) for k in _STATE_KEYS)
            line = (parse_fraction(ct["normal"][0], "normal"), parse_fraction(ct["normal"][1], "normal"),
                    parse_fraction(ct["bound"], "bound"))
            sc = state_cuts(base, axes, *st)
            if (ct["kind"], line) not in sc.forms:
                bad.append(f"cut {i}: {ct.get('inequality')} is not what state {ct['state']} implies")
                continue
            w = _read_pt(axes, ct["witness"]["gains"])
            if not (box[0][0] <= w[0] <= box[0][1] and box[1][0] <= w[1] <= box[1][1]):
                bad.append(f"cut {i}: witness outside the box")
            if line[0] * w[0] + line[1] * w[1] <= line[2]:
                bad.append(f"cut {i}: witness {ct['witness']['gains']} is not beyond the cut")
            cx = exact_margin(gains_config(base, axes, w), *st)
            if cx is None or cx.margin >= 0 or fraction_str(cx.margin) != ct["witness"]["margin"]:
                bad.append(f"cut {i}: the witness's exact margin at the state is "
                           f"{None if cx is None else fraction_str(cx.margin)}, not the stored negative "
                           f"{ct['witness']['margin']}")
            lines.append(line)
    except (CbfcertError, KeyError, TypeError, ValueError, IndexError) as err:
        bad.append(f"cut unreadable: {err}")
    rep.add("cuts", not bad, f"{len(lines)} cuts re-derived from their states; each witness's exact margin < 0"
            if not bad else "; ".join(bad[:3]))

    # outer polygon and tightness
    try:
        outer = polygon_points(outer_polygon(box, lines))
        stored = [_read_pt(axes, d) for d in data["outer"]["vertices"]]
        if status == "empty":
            ok = True
        else:
            ok = outer == stored and data["outer"]["area"] == fraction_str(polygon_area(outer))
        rep.add("outer-polygon", ok, f"outer polygon = box ∩ cuts recomputed ({len(outer)} vertices)" if ok else
                "the stored outer polygon or its area is not the box cut by the stored cuts")
        inside = all(ln[0] * p[0] + ln[1] * p[1] <= ln[2] for ln in lines for p in verts)
        rep.add("inner-in-outer", inside, "every certified vertex satisfies every cut" if inside else
                "a certified vertex violates a cut: certificate and cut contradict each other")
        oa = polygon_area(outer)
        tight = polygon_area(convex_hull(verts)) / oa if oa > 0 else Fraction(0)
        if status != "empty":
            ok = data.get("tightness_exact") == fraction_str(tight)
            rep.add("tightness", ok, f"tightness {float(tight):.6f} = area(inner)/area(outer) recomputed" if ok else
                    f"stored tightness {data.get('tightness_exact')} != recomputed {fraction_str(tight)}")
    except (CbfcertError, KeyError, TypeError) as err:
        rep.add("outer-polygon", False, f"outer polygon unreadable: {err}")
        return rep

    # status evidence
    if status == "empty":
        es = data.get("empty_state")
        if verts:
            rep.add("empty", False, "status empty but the certificate lists certified vertices")
        elif es:
            try:
                st = tuple(parse_fraction(es[k], k) for k in _STATE_KEYS)
                sc = state_cuts(base, axes, *st)
                rep.add("empty", sc.infeasible is not None,
                        f"re-checked: {sc.infeasible}" if sc.infeasible else
                        "the stored state does allow some gains: the empty claim is not shown")
            except (CbfcertError, KeyError) as err:
                rep.add("empty", False, f"empty-region state unusable: {err}")
        else:
            rep.add("empty", not outer, "the cuts leave no gain of the box" if not outer else
                    "the cuts leave part of the box: the empty claim is not shown")
    elif status == "non-empty":
        rep.add("non-empty", bool(verts), f"{len(verts)} certified vertices" if verts else
                "status non-empty without certified vertices")
    elif status == "undecided":
        rep.add("undecided", not verts, "no certified vertex" if not verts else
                "status undecided but the certificate lists certified vertices (it is non-empty)")

    # every claim-bearing field re-derived from the configuration and the evidence
    try:
        expected = copy.deepcopy(data)
        expected["axes"] = list(axes)
        expected["box"] = {axes[i]: [fraction_str(box[i][0]), fraction_str(box[i][1])] for i in (0, 1)}
        expected["fixed"] = {k: fraction_str(v) for k, v in _fixed(base, axes).items()}
        expected["claim"] = {"words": _claim_words_for(base, axes, box), "convexity": CONVEXITY_WORDS}
        hull = convex_hull(verts)
        expected["inner"] = {"vertices": [_pt(axes, q) for q in hull], "area": fraction_str(polygon_area(hull)),
                             "area_float": float(polygon_area(hull)),
                             "words": "convex hull of the engine-certified vertices below (counter-clockwise)"}
        expected["outer"] = {"vertices": [_pt(axes, q) for q in outer], "area": fraction_str(polygon_area(outer)),
                             "area_float": float(polygon_area(outer)),
                             "words": "the box intersected with the cuts' half-planes (counter-clockwise)"}
        if status == "empty":
            expected["outer"] = data["outer"] if isinstance(data.get("outer"), dict) else expected["outer"]
        oa = polygon_area(outer)
        tight = polygon_area(hull) / oa if oa > 0 else Fraction(0)
        if status != "empty":
            expected["tightness"] = float(tight)
            expected["tightness_exact"] = fraction_str(tight)
        for i, ct in enumerate(expected.get("cuts", [])):
            line = lines[i] if i < len(lines) else None
            if line is not None:
                ct["inequality"] = _inequality_text(axes, line)
        expected["cut_words"] = _CUT_WORDS
        # only the fields the writer produces: anything added is a difference
        for k in list(expected):
            if k not in _REGION_FIELDS and k != "digest":
                expected.pop(k)
        diffs = [d for d in differences(data, expected) if not _region_informational(d)]
    except (CbfcertError, KeyError, TypeError, ValueError, IndexError) as err:
        diffs = [f"unreadable ({err})"]
    rep.add("claim-fields", not diffs, "claim, box, fixed gains, polygons, areas and tightness equal their "
            "re-derivation" if not diffs else f"{len(diffs)} field(s) differ from their re-derivation: "
            + ", ".join(diffs[:6]))
    return rep


_CUT_WORDS = ("a cut from state x: for the gains beyond it the CCC command exceeds the largest input "
              "y = ((v1 - v) - rho_v1 a1 + gamma b)/rho_v the CBF condition allows there while y lies "
              "between the input limits, so sat(u) > y and the margin at x is negative (kind "
              "input-bound); or gamma b < rho_v lo - c, so even the lowest input fails (braking-limit)")

#: every top-level field :func:`region_certificate` writes
_REGION_FIELDS = ("schema", "schema_version", "kind", "created_utc", "command", "tool", "config", "axes", "box",
                  "fixed", "status", "verdict", "claim", "empty_reason", "empty_state", "inner", "vertices",
                  "outer", "cuts", "cut_words", "tightness", "tightness_exact", "falsified_gains",
                  "inconclusive_gains", "certified_points", "stats", "seconds", "notes", "figures")

#: region-certificate fields that are not evidence (search records, timings, labels)
REGION_INFORMATIONAL = ("created_utc", "command", "tool", "config.name", "config.path", "vertices.*.method",
                        "vertices.*.seconds", "cuts.*.source", "falsified_gains", "inconclusive_gains",
                        "certified_points", "stats", "seconds", "notes", "figures", "empty_reason")


def _region_informational(diff_path: str) -> bool:
    parts = ["*" if x.isdigit() else x for x in diff_path.split(" ")[0].split(".")]
    for pat in REGION_INFORMATIONAL:
        pp = pat.split(".")
        if len(parts) >= len(pp) and all(a == b for a, b in zip(parts, pp)):
            return True
    return False


def _inequality_text(axes, line) -> str:
    """The cut ``n . theta <= bound`` in words, as :meth:`verify.regions.Cut.inequality` writes it."""
    terms = []
    for c, n in zip(line[:2], axes):
        if c:
            terms.append(f"{'-' if c < 0 else '+'} {fraction_str(abs(c))}*{n}")
    text = " ".join(terms).lstrip("+ ") if terms else "0"
    return f"{text} <= {fraction_str(line[2])}"
