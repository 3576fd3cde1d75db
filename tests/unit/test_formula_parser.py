"""The whitelist formula parser of the ``expression`` model (rho_models/_parser.py).

Examples that must be accepted (and their exact sympy form), examples that must be
rejected (with the construct, position and rule in the message), the limits, and a
Hypothesis fuzz over random text and random Python syntax trees showing that the parser
only ever returns a sympy expression or raises FormulaError, and executes nothing (an
audit hook watches for code execution, process creation and file access; a canary
builtin would record any call).
"""

from __future__ import annotations

import ast
import builtins
import os
import pathlib
import sys
from fractions import Fraction

import pytest
import sympy
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from controllers.errors import ConfigError, FormulaError
from controllers.symbols import v as V, v1 as V1
from rho_models._parser import MAX_DEPTH, MAX_LENGTH, check_parameter_name, parse_formula
from tests.property.strategies import allowed_formula_trees, formula_texts, python_syntax_trees

R = sympy.Rational
PARAMS = {"d0": Fraction(5), "T": Fraction(3, 2)}
d0s, Ts = sympy.Symbol("d0", real=True), sympy.Symbol("T", real=True)


# ---- accepted ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, want", [
    ("d0 + T*v - 0.01*v**2", 5 + R(3, 2) * V - V**2 / 100),
    ("0.1", R(1, 10)),
    ("1e-3*v + 2.5E2", V / 1000 + 250),
    ("1_000 + 0x10", sympy.Integer(1016)),
    ("-v + +v1", -V + V1),
    ("(v - v1)/T", (V - V1) * R(2, 3)),
    ("v**-2 + v**0", V**-2 + 1),
    ("max(0, T*(v - v1)) + d0", sympy.Max(0, R(3, 2) * (V - V1)) + 5),
    ("min(v, v1, 30)", sympy.Min(V, V1, 30)),
    ("sqrt(v**2 + v1)", sympy.sqrt(V**2 + V1)),
    ("v**0.5 + v**(1/2) + v**-(1/2)", 2 * sympy.sqrt(V) + 1 / sympy.sqrt(V)),
    ("v if v < 20 else 20", sympy.Piecewise((V, V < 20), (20, True))),
    ("T*v if 0 <= v1 < v else d0",
     sympy.Piecewise((R(3, 2) * V, sympy.And(V1 >= 0, V1 < V)), (5, True))),
    ("Piecewise((v, v >= v1), (v1, True))", sympy.Piecewise((V, V >= V1), (V1, True))),
    ("Piecewise((1, v > 3), (2, v > 2), (3, True))",
     sympy.Piecewise((1, V > 3), (2, V > 2), (3, True))),
    ("(v\n + 1)", V + 1),
])
def test_accepted_examples(text, want):
    got = parse_formula(text, PARAMS)
    assert sympy.simplify(got - want) == 0 if not got.has(sympy.Piecewise) else got == want
    assert not got.atoms(sympy.Float)  # exact numbers only


def test_unbound_parameter_names_become_symbols():
    got = parse_formula("d0 + T*v", ["d0", "T"])
    assert got == d0s + Ts * V
    assert parse_formula("v", []) == V


def test_decimal_literals_are_exact():
    assert parse_formula("0.1 + 0.2", {}) == R(3, 10)
    assert parse_formula("1.0000000000000000000001", {}) == R(10**22 + 1, 10**22)
    assert parse_formula("123456789012345678901234567890", {}) == 123456789012345678901234567890


# ---- rejected ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, fragment", [
    ("__import__('os')", "function '__import__' at column 1 is not allowed (allowed: v, v1, d0, T;"),
    ("__import__('os').system('ls')", "attribute access"),
    ("v.__class__", "attribute access at column 1"),
    ("(lambda: 1)()", "call of a lambda"),
    ("lambda: v", "lambda"),
    ("v**99999", "exponent 99999 at column 4"),
    ("v**v1", "exponent"),
    ("v**T", "exponent"),
    ("v**1.5", "exponent 3/2"),
    ("open('x')", "function 'open'"),
    ("[v][0]", "subscript"),
    ("[v]", "list"),
    ("(v, v1)", "tuple"),
    ('"a"', "string literal"),
    ("b'a'", "bytes literal"),
    ("None", "None"),
    ("True", "boolean literal"),
    ("2j", "complex literal"),
    ("...", "Ellipsis"),
    ("v if True else v1", "constant condition True"),
    ("v if v else v1", "as a condition"),
    ("v if v < 1 and v1 < 2 else 0", "boolean operator"),
    ("v < 3", "comparison at column 1"),
    ("v if v == 3 else 0", "comparison '=='"),
    ("x + 1", "name 'x' at column 1 is not allowed"),
    ("v + y", "name 'y' at column 5"),
    ("sqrt", "function name 'sqrt' without a call"),
    ("sqrt(v, v1)", "sqrt takes exactly 1 argument"),
    ("min(v)", "min takes 2 to 16 arguments"),
    ("max(v, key=v1)", "keyword argument 'key='"),
    ("max(*v)", "starred argument"),
    ("v(3)", "call of 'v' (not a function)"),
    ("[v for v in v1]", "comprehension"),
    ("(y := v)", "assignment expression"),
    ("v // 2", "operator '//'"),
    ("v % 2", "operator '%'"),
    ("v @ v1", "operator '@'"),
    ("v & 1", "operator '&'"),
    ("~v", "unary operator '~'"),
    ("not v", "unary operator 'not'"),
    ("f'{v}'", "f-string"),
    ("{v: 1}", "dict"),
    ("Piecewise((v, v < 1))", "last Piecewise pair must be (expr, True)"),
    ("Piecewise((v, True), (v1, True))", "condition True before the last pair"),
    ("Piecewise(v, True)", "not a pair"),
    ("1/0", "division by zero"),
    ("v/(v1 - v1)", "division by zero"),
    ("0**-1", "division by zero"),
    ("sqrt(-1)", "square root of a negative number"),
    ("v +* 3", "syntax error at column 4"),
    ("v <", "syntax error at the end"),
    ("v\x00", "null bytes"),
    ("", "empty"),
    ("1e999999999", "decimal exponent"),
    ("((((2**8)**8)**8)**8)**8", "4096 bits"),
    ("(((v**8)**8)**8)", "degree"),
    ("0 if (1 if v < 1 else 0) < 2 else 1", "conditional inside a condition"),
])
def test_rejected_examples(text, fragment):
    with pytest.raises(FormulaError) as err:
        parse_formula(text, PARAMS)
    assert fragment in str(err.value), str(err.value)
    assert str(err.value).startswith("formula = ")
    assert isinstance(err.value, ConfigError)


def test_example_message_in_full():
    with pytest.raises(FormulaError) as err:
        parse_formula("__import__('os')", PARAMS)
    assert str(err.value) == (
        "formula = \"__import__('os')\": function '__import__' at column 1 is not allowed "
        "(allowed: v, v1, d0, T; functions sqrt, min, max, Piecewise)"
    )


def test_position_is_a_character_column_even_after_unicode():
    with pytest.raises(FormulaError, match="column 9"):
        parse_formula("v + 0 + é", {})  # the name é is the 9th character
    with pytest.raises(FormulaError, match="line 2, column 3"):
        parse_formula("(v +\n  x)", {})


def test_limits():
    with pytest.raises(FormulaError, match="too long"):
        parse_formula("v" + " + v" * (MAX_LENGTH // 4 + 1), {})
    deep = "(" * 30 + "-" * (MAX_DEPTH + 5) + "v" + ")" * 30
    with pytest.raises(FormulaError, match="nested deeper"):
        parse_formula(deep, {})
    with pytest.raises(FormulaError, match="nested deeper"):
        parse_formula(" + ".join(["v"] * (MAX_DEPTH + 5)), {})
    wide = "max(" + ",".join("min(" + ",".join(["v"] * 16) + ")" for _ in range(16)) + ")"
    assert len(wide + "+" + wide) <= MAX_LENGTH
    with pytest.raises(FormulaError, match="syntax nodes"):
        parse_formula(wide + "+" + wide, {})
    # within the limits
    assert parse_formula(" + ".join(["v"] * 40), {}) == 40 * V
    assert parse_formula("(v + 1)**8", {}) == (V + 1) ** 8


@pytest.mark.parametrize("name, fragment", [
    ("v", "state variable"), ("v1", "state variable"), ("sqrt", "function name"),
    ("Piecewise", "function name"), ("min", "function name"), ("lambda", "keyword"),
    ("True", "keyword"), ("1a", "letters"), ("_x", "letters"), ("a-b", "letters"),
    ("", "letters"), ("é", "letters"),
])
def test_bad_parameter_names(name, fragment):
    with pytest.raises(FormulaError, match=fragment):
        check_parameter_name(name)
    with pytest.raises(FormulaError, match=fragment):
        parse_formula("v", {name: 1})
    with pytest.raises(FormulaError, match=fragment):
        parse_formula("v", [name])


def test_non_string_and_bad_values():
    with pytest.raises(FormulaError, match="must be a string"):
        parse_formula(3, {})  # type: ignore[arg-type]
    with pytest.raises(FormulaError, match="T"):
        parse_formula("T*v", {"T": "fast"})
    with pytest.raises(FormulaError, match="mapping or a list"):
        parse_formula("T*v", "T")  # type: ignore[arg-type]
    assert parse_formula("T*v", {"T": 0.1}) == V / 10


def test_the_parser_never_calls_eval_like_functions():
    src = pathlib.Path(sys.modules["rho_models._parser"].__file__).read_text(encoding="utf-8")
    tree = ast.parse(src)
    calls = [n.func for n in ast.walk(tree) if isinstance(n, ast.Call)]
    names = {f.id for f in calls if isinstance(f, ast.Name)}
    attrs = {f.attr for f in calls if isinstance(f, ast.Attribute)}
    assert not names & {"eval", "exec", "compile", "__import__", "sympify", "parse_expr", "S"}
    assert not attrs & {"eval", "exec", "sympify", "parse_expr", "S", "lambdify", "literal_eval",
                        "__import__", "import_module"}
    assert "parse" in attrs  # ast.parse is the one entry point (the check sees calls)


# ---- fuzz: only sympy or FormulaError, and nothing executes -------------------------------
_WATCH = {"on": False, "events": []}
_ALLOWED_DIRS = tuple(
    os.path.dirname(os.path.dirname(m.__file__))
    for m in (sympy, os) if getattr(m, "__file__", None)
) + (sys.prefix, sys.base_prefix)


def _audit(event, args):  # pragma: no cover - runs inside the interpreter's audit machinery
    if not _WATCH["on"]:
        return
    if event == "exec":
        code = args[0]
        filename = getattr(code, "co_filename", "")
        if not filename.startswith(_ALLOWED_DIRS):  # module code from sympy/stdlib is fine
            _WATCH["events"].append((event, filename))
    elif event == "compile":
        # ast.parse compiles the formula text to an AST; nothing else may compile
        src = args[0].decode("utf-8", "replace") if isinstance(args[0], bytes) else args[0]
        if args[1] != "<unknown>" or src != _WATCH.get("text"):
            _WATCH["events"].append((event, args[1]))
    elif event == "open":
        path = str(args[0])
        if not path.startswith(_ALLOWED_DIRS):
            _WATCH["events"].append((event, path))
    elif event.startswith(("os.system", "os.exec", "os.spawn", "os.posix_spawn", "os.fork",
                           "subprocess.", "socket.", "ctypes.", "os.remove", "os.rename",
                           "shutil.", "os.kill")):
        _WATCH["events"].append((event, repr(args)[:80]))


_HOOKED = False


_TRAPPED = ("eval", "open", "print", "input", "breakpoint")


@pytest.fixture
def watched(monkeypatch):
    """Run the parser with an audit hook and trapped builtins that record any execution.

    While the parser runs: the audit hook records code execution (other than module code
    of sympy/the standard library, which lazy imports may load), every compile except
    ast.parse of the formula itself, file opens outside the installation, and process,
    socket and file-system events; builtins eval/open/print/... and a ``cbfcert_canary``
    builtin (which the fuzzers call in their formulas) record every call. (``exec`` is
    left to the audit hook: the import machinery calls the builtin.)
    """
    global _HOOKED
    if not _HOOKED:
        sys.addaudithook(_audit)  # hooks cannot be removed; it is inert unless "on"
        _HOOKED = True
    calls = []

    def canary(*args, **kwargs):
        calls.append(("canary", args))
        return 0

    def trap(name):
        def f(*args, **kwargs):
            calls.append((name, args))
            raise RuntimeError(f"{name} called during parsing")
        return f

    monkeypatch.setattr(builtins, "cbfcert_canary", canary, raising=False)
    traps = {name: trap(name) for name in _TRAPPED}

    def run(text, parser=parse_formula):
        calls.clear()
        _WATCH["events"].clear()
        _WATCH["text"] = text
        saved = {name: getattr(builtins, name) for name in _TRAPPED}
        for name, f in traps.items():
            setattr(builtins, name, f)
        _WATCH["on"] = True
        try:
            out = parser(text, ["d0", "T"])
        except FormulaError:
            out = None
        finally:
            _WATCH["on"] = False
            for name, f in saved.items():
                setattr(builtins, name, f)
        assert not calls, calls
        assert not _WATCH["events"], _WATCH["events"]
        if out is not None:
            assert isinstance(out, sympy.Expr)
            assert out.free_symbols <= {V, V1, d0s, Ts}
        return out

    # warm sympy's lazy imports up outside the watch
    parse_formula("Piecewise((max(v, 1), v < 2), (min(sqrt(v1), 3), True)) + (v if v < 1 else 2)", ["d0"])
    return run


_REAL_EXEC, _REAL_COMPILE, _REAL_OPEN = builtins.exec, builtins.compile, builtins.open


@pytest.mark.parametrize("how", ["canary", "exec", "open", "eval"])
def test_watch_detects_execution(watched, tmp_path, how):
    """The watch itself must be able to fail: code that runs, or a file opened, trips it."""

    def evil(text, params):
        if how == "canary":
            builtins.cbfcert_canary()
        elif how == "exec":
            _REAL_EXEC(_REAL_COMPILE("x = 1", "<formula>", "exec"), {})
        elif how == "eval":
            try:
                builtins.eval("1")
            except RuntimeError:
                pass
        else:
            with _REAL_OPEN(tmp_path / "x", "w"):
                pass
        return V

    with pytest.raises(AssertionError):
        watched("1", parser=evil)


_FUZZ = settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                        HealthCheck.function_scoped_fixture])


@_FUZZ
@given(text=formula_texts())
def test_fuzz_random_text(watched, text):
    watched(text)


@_FUZZ
@given(text=python_syntax_trees())
def test_fuzz_random_syntax_trees(watched, text):
    watched(text)


@_FUZZ
@given(pair=allowed_formula_trees())
def test_fuzz_allowed_trees_mutated(watched, pair):
    """Allowed formulas with one random construct appended stay safe as well."""
    text, _ = pair
    watched(text)
    for suffix in (".real", "[0]", "(1)", " if v else 0", " + __import__('os')", " + cbfcert_canary()"):
        assert watched(text + suffix) is None or suffix == "(1)"


# ---- differential: the translation means what Python would compute ----------------------
POINT = {"v": Fraction(3, 2), "v1": Fraction(7, 3), "d0": Fraction(2), "T": Fraction(6, 5)}


class _Undefined(Exception):
    pass


def _reference(node, text):
    """Evaluate an allowed-grammar AST with Fractions (a tiny independent interpreter)."""
    if isinstance(node, ast.Constant):
        return Fraction(ast.get_source_segment(text, node) or repr(node.value))
    if isinstance(node, ast.Name):
        return POINT[node.id]
    if isinstance(node, ast.UnaryOp):
        return -_reference(node.operand, text)
    if isinstance(node, ast.BinOp):
        a = _reference(node.left, text)
        if isinstance(node.op, ast.Pow):
            n = node.right.value
            if a == 0 and n < 0:
                raise _Undefined
            return a**n
        b = _reference(node.right, text)
        if isinstance(node.op, ast.Add):
            return a + b
        if isinstance(node.op, ast.Sub):
            return a - b
        if isinstance(node.op, ast.Mult):
            return a * b
        if b == 0:
            raise _Undefined
        return a / b
    if isinstance(node, ast.Call):
        vals = [_reference(x, text) for x in node.args]
        return min(vals) if node.func.id == "min" else max(vals)
    if isinstance(node, ast.IfExp):
        c = node.test
        a, b = _reference(c.left, text), _reference(c.comparators[0], text)
        op = type(c.ops[0])
        ok = {ast.Lt: a < b, ast.LtE: a <= b, ast.Gt: a > b, ast.GtE: a >= b}[op]
        return _reference(node.body if ok else node.orelse, text)
    raise AssertionError(type(node))


@settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(pair=allowed_formula_trees())
def test_translation_agrees_with_a_reference_interpreter(pair):
    text, _ = pair
    tree = ast.parse(text, mode="eval").body  # the unparsed text, re-read
    try:
        want = _reference(tree, text)
    except _Undefined:
        want = None
    try:
        got = parse_formula(text, ["d0", "T"])
    except FormulaError as err:
        # undefined somewhere symbolically (1/0), or over the degree limit
        assert want is None or any(
            w in str(err) for w in ("undefined", "degree", "conditional inside a condition")
        ), str(err)
        return
    assume(want is not None)  # undefined only at this point (e.g. 1/(v - 3/2))
    subs = {V: R(POINT["v"]), V1: R(POINT["v1"]), d0s: R(POINT["d0"]), Ts: R(POINT["T"])}
    value = got.subs(subs)
    assert value.is_Rational and Fraction(int(value.p), int(value.q)) == want, (text, got, value, want)


def test_nested_min_max_leaves_no_unevaluated_numeric_node():
    # found by the reference-interpreter property in CI: sympy factored this into
    # Max(v, Min(2, 3)) with Min(2, 3) unevaluated, so rho(1, .) was not a rational
    got = parse_formula("min(max(2, v), max(3, v))", ["d0", "T"])
    for x in (0, 1, 2, 5):
        val = got.subs({V: R(x)})
        assert val.is_Rational and val == max(2, x)
