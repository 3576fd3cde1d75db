"""Whitelist parser for user formulas of the ``expression`` critical distance (docs/rho-models.md#user-formulas).

The text is parsed by :func:`ast.parse` (mode ``"eval"``) and translated node by node
into sympy objects built directly (``sympy.Add``, ``Mul``, ``Pow``, ``Rational``,
``Min``, ``Max``, ``Piecewise``, ``sqrt``, relationals). Nothing from the text is ever
evaluated: no ``eval``/``exec``/``sympify``/``parse_expr``, no attribute lookup, no call
of anything but the four whitelisted constructors.

Grammar (everything else raises :class:`~controllers.errors.FormulaError` naming the
construct, its column and the rule):

* numbers: int and float literals, taken exactly from their decimal text (``0.1`` is
  ``1/10``);
* names: ``v``, ``v1`` and the declared parameters;
* binary ``+ - * / **`` and unary ``+ -``; the exponent of ``**`` is an integer literal
  ``n`` with ``|n| <= 8``, or ``1/2`` / ``0.5`` (square root), optionally negated;
* calls ``sqrt(x)``, ``min(a, b, ...)``, ``max(a, b, ...)`` (2 to 16 arguments);
* conditionals ``a if cond else b`` and ``Piecewise((a, cond), ..., (b, True))``, where
  ``cond`` is a comparison ``<, <=, >, >=`` (possibly chained, ``0 <= v < 20``) of
  allowed expressions.

Limits: at most 2000 characters, AST depth 50, 1000 nodes, polynomial degree bound 64,
numbers of at most 4096 bits.
"""

from __future__ import annotations

import ast
import keyword
import re
import warnings
from collections.abc import Iterable, Mapping
from fractions import Fraction

import sympy

from controllers.errors import ConfigError, FormulaError
from controllers.exact import to_fraction
from controllers.symbols import v as V_SYM, v1 as V1_SYM

__all__ = [
    "parse_formula",
    "check_parameter_name",
    "STATE_NAMES",
    "FUNCTION_NAMES",
    "MAX_LENGTH",
    "MAX_DEPTH",
    "MAX_NODES",
    "MAX_EXPONENT",
    "MAX_DEGREE",
]

STATE_NAMES = ("v", "v1")
FUNCTION_NAMES = ("sqrt", "min", "max", "Piecewise")
MAX_LENGTH = 2000
MAX_DEPTH = 50
MAX_NODES = 1000
MAX_EXPONENT = 8
MAX_DEGREE = 64
MAX_BITS = 4096
MAX_ARGS = 16
MAX_DECIMAL_EXPONENT = 400

_RESERVED = frozenset(STATE_NAMES + FUNCTION_NAMES) | frozenset(keyword.kwlist)
_PARAM_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_HALF = Fraction(1, 2)

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_OTHER_BINOPS = {
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<",
    ast.RShift: ">>", ast.BitOr: "|", ast.BitXor: "^", ast.BitAnd: "&",
}
_CMPOPS = {ast.Lt: sympy.Lt, ast.LtE: sympy.Le, ast.Gt: sympy.Gt, ast.GtE: sympy.Ge}
_OTHER_CMPOPS = {
    ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
    ast.NotIn: "not in",
}
_BAD_ATOMS = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo)

_DESCRIPTIONS: dict[type, str] = {
    ast.Attribute: "attribute access",
    ast.Subscript: "subscript",
    ast.Lambda: "lambda",
    ast.ListComp: "comprehension",
    ast.SetComp: "comprehension",
    ast.DictComp: "comprehension",
    ast.GeneratorExp: "generator expression",
    ast.NamedExpr: "assignment expression ':='",
    ast.Starred: "starred expression '*'",
    ast.BoolOp: "boolean operator (and/or)",
    ast.List: "list",
    ast.Tuple: "tuple",
    ast.Set: "set",
    ast.Dict: "dict",
    ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Slice: "slice",
}


def check_parameter_name(name: object) -> str:
    """Check one declared parameter name of an ``expression`` formula.

    A name is ASCII letters, digits and ``_``, starts with a letter, and is not a state
    name (``v``, ``v1``), a function name (``sqrt``, ``min``, ``max``, ``Piecewise``) or a
    Python keyword.

    Raises
    ------
    FormulaError
        If the name breaks the rule.
    """
    if not isinstance(name, str) or not _PARAM_NAME.match(name):
        raise FormulaError(
            f"parameter name {name!r}: must be letters, digits and '_' starting with a "
            "letter (e.g. d0, T, a_e)"
        )
    if name in _RESERVED:
        what = (
            "a state variable" if name in STATE_NAMES
            else "a function name" if name in FUNCTION_NAMES
            else "a Python keyword"
        )
        raise FormulaError(
            f"parameter name {name!r}: is {what} and cannot name a parameter; rename it"
        )
    return name


def parse_formula(
    text: object, params: Mapping[str, object] | Iterable[str] = ()
) -> sympy.Expr:
    """Translate a whitelisted formula into a sympy expression in ``v, v1``.

    Parameters
    ----------
    text : str
        The formula, e.g. ``"d0 + T*v - 0.01*v**2"``.
    params : mapping or iterable of str
        Declared parameters. A mapping binds each name to its exact value (Fraction, int,
        sympy Rational, ...), which is substituted; a plain iterable of names leaves each
        as a real sympy Symbol of that name.

    Returns
    -------
    sympy.Expr
        The formula built from :data:`controllers.symbols.v`, ``v1``, sympy Rationals
        and (for unbound names) parameter symbols.

    Raises
    ------
    FormulaError
        If the text is not in the grammar (module docstring), breaks a limit, or is
        undefined (division by zero, square root of a negative constant).
    """
    names = _bind_names(params)
    return _Translator(text, names).run()


def _bind_names(params: Mapping[str, object] | Iterable[str]) -> dict[str, sympy.Expr]:
    if isinstance(params, str):
        raise FormulaError(f"params = {params!r}: must be a mapping or a list of names")
    out: dict[str, sympy.Expr] = {}
    if isinstance(params, Mapping):
        for name, value in params.items():
            check_parameter_name(name)
            out[name] = _to_rational(value, name)
    else:
        for name in params:
            check_parameter_name(name)
            out[name] = sympy.Symbol(name, real=True)
    return out


def _to_rational(value: object, name: str) -> sympy.Expr:
    if isinstance(value, sympy.Rational):
        return value
    try:
        x = to_fraction(value, name)
    except FormulaError:
        raise
    except ConfigError as err:  # rephrase as a formula error
        raise FormulaError(str(err)) from None
    return sympy.Rational(x.numerator, x.denominator)


class _Translator:
    """One translation: the text, the bound names, and the error formatting."""

    def __init__(self, text: object, names: dict[str, sympy.Expr]) -> None:
        if not isinstance(text, str):
            raise FormulaError(f"formula = {text!r}: must be a string (got {type(text).__name__})")
        self.text = text
        self.names = names
        self.lines = text.splitlines() or [""]

    # ---- errors -----------------------------------------------------------------------
    def _shown(self) -> str:
        t = self.text if len(self.text) <= 80 else self.text[:77] + "..."
        return repr(t)

    def _col(self, node: ast.AST) -> str:
        lineno = getattr(node, "lineno", None)
        col = getattr(node, "col_offset", None)
        if lineno is None or col is None:
            return ""
        line = self.lines[lineno - 1] if 0 < lineno <= len(self.lines) else ""
        ch = len(line.encode("utf-8")[:col].decode("utf-8", errors="ignore")) + 1
        return f" at line {lineno}, column {ch}" if len(self.lines) > 1 else f" at column {ch}"

    def _allowed(self) -> str:
        return (
            "allowed: " + ", ".join(list(STATE_NAMES) + list(self.names))
            + "; functions " + ", ".join(FUNCTION_NAMES)
        )

    def fail(self, what: str, node: ast.AST | None, rule: str) -> FormulaError:
        where = self._col(node) if node is not None else ""
        return FormulaError(f"formula = {self._shown()}: {what}{where} is not allowed ({rule})")

    def fail_plain(self, message: str, node: ast.AST | None = None) -> FormulaError:
        where = self._col(node) if node is not None else ""
        return FormulaError(f"formula = {self._shown()}: {message}{where}")

    # ---- driver -----------------------------------------------------------------------
    def run(self) -> sympy.Expr:
        text = self.text
        if len(text) > MAX_LENGTH:
            raise FormulaError(
                f"formula = {self._shown()}: {len(text)} characters is too long (at most "
                f"{MAX_LENGTH})"
            )
        if not text.strip():
            raise FormulaError(f"formula = {text!r}: is empty; write rho in v and v1, e.g. 'd0 + T*v'")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                tree = ast.parse(text, mode="eval")
        except SyntaxError as err:
            where = ""
            if err.lineno is not None and err.offset is not None:
                line = self.lines[err.lineno - 1] if 0 < err.lineno <= len(self.lines) else ""
                if err.offset < 1 or err.offset > len(line):
                    where = " at the end" if len(self.lines) == 1 else f" at the end of line {err.lineno}"
                elif len(self.lines) > 1:
                    where = f" at line {err.lineno}, column {err.offset}"
                else:
                    where = f" at column {err.offset}"
            raise FormulaError(
                f"formula = {self._shown()}: syntax error{where}: {err.msg}"
            ) from None
        except (ValueError, RecursionError, MemoryError) as err:
            raise FormulaError(f"formula = {self._shown()}: cannot be parsed: {err}") from None
        self._check_size(tree)
        try:
            expr, _deg = self.value(tree.body)
        except FormulaError:
            raise
        except (TypeError, ValueError, ArithmeticError, RecursionError, MemoryError,
                sympy.SympifyError) as err:
            raise FormulaError(
                f"formula = {self._shown()}: cannot be built ({type(err).__name__}: {err})"
            ) from None
        if expr.has(*_BAD_ATOMS) or expr.has(sympy.I):
            raise self.fail_plain("is undefined (division by zero or square root of a negative number)")
        return expr

    def _check_size(self, tree: ast.AST) -> None:
        count = 0
        stack: list[tuple[ast.AST, int]] = [(tree, 0)]
        while stack:
            node, depth = stack.pop()
            count += 1
            if count > MAX_NODES:
                raise FormulaError(
                    f"formula = {self._shown()}: more than {MAX_NODES} syntax nodes (limit); "
                    "simplify the formula"
                )
            if depth > MAX_DEPTH:
                raise self.fail_plain(
                    f"is nested deeper than {MAX_DEPTH} levels (limit; a sum of more than "
                    f"{MAX_DEPTH} terms counts as that deep); simplify the formula", node
                )
            for child in ast.iter_child_nodes(node):
                stack.append((child, depth + 1))

    # ---- checks on built values ---------------------------------------------------------
    def _checked(self, expr: sympy.Expr, deg: int, node: ast.AST) -> tuple[sympy.Expr, int]:
        if deg > MAX_DEGREE:
            raise self.fail_plain(
                f"has polynomial degree up to {deg}, above the limit {MAX_DEGREE},", node
            )
        parts = (expr,) + tuple(expr.args)
        if any(p in _BAD_ATOMS for p in parts):
            raise self.fail_plain("is undefined (division by zero)", node)
        if any(p == sympy.I or p == -sympy.I for p in parts) or (expr.is_number and expr.has(sympy.I)):
            raise self.fail_plain("is undefined (square root of a negative number)", node)
        if expr.is_Rational:
            self._check_bits(expr.p, expr.q, node)
        return expr, deg

    def _check_bits(self, p: int, q: int, node: ast.AST) -> None:
        if abs(p).bit_length() > MAX_BITS or abs(q).bit_length() > MAX_BITS:
            raise self.fail_plain(f"has a number with more than {MAX_BITS} bits (limit)", node)

    # ---- literals -----------------------------------------------------------------------
    def _number(self, node: ast.Constant) -> Fraction:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = {str: "string literal", bytes: "bytes literal", complex: "complex literal",
                    type(None): "None", bool: "boolean literal", type(...): "Ellipsis"}.get(
                type(value), f"literal of type {type(value).__name__}")
            raise self.fail(kind + f" {value!r}", node, "only int and float numbers")
        if isinstance(value, int):
            self._check_bits(value, 1, node)
            return Fraction(value)
        seg = ast.get_source_segment(self.text, node) or repr(value)
        seg = seg.replace("_", "").strip().lower()
        mant, _, exp = seg.partition("e")
        if exp:
            try:
                e = int(exp)
            except ValueError:
                raise self.fail_plain(f"number {seg!r} cannot be read", node) from None
            if abs(e) > MAX_DECIMAL_EXPONENT:
                raise self.fail_plain(
                    f"number {seg!r} has a decimal exponent beyond +-{MAX_DECIMAL_EXPONENT} (limit)",
                    node,
                )
        try:
            x = Fraction(seg)
        except (ValueError, ZeroDivisionError):
            raise self.fail_plain(f"number {seg!r} cannot be read exactly", node) from None
        self._check_bits(x.numerator, x.denominator, node)
        return x

    def _literal(self, node: ast.AST) -> Fraction | None:
        """A pure numeric literal (``3``, ``-2``, ``0.5``, ``1/2``, ``-(1/2)``) or None."""
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            return self._number(node)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            x = self._literal(node.operand)
            if x is None:
                return None
            return -x if isinstance(node.op, ast.USub) else x
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            a, b = self._literal(node.left), self._literal(node.right)
            if a is None or b is None or b == 0:
                return None
            return a / b
        return None

    # ---- expressions --------------------------------------------------------------------
    def value(self, node: ast.AST) -> tuple[sympy.Expr, int]:
        """Translate a value node: returns ``(expr, degree bound)``."""
        if isinstance(node, ast.Constant):
            x = self._number(node)
            return self._checked(sympy.Rational(x.numerator, x.denominator), 0, node)
        if isinstance(node, ast.Name):
            return self._name(node)
        if isinstance(node, ast.BinOp):
            return self._binop(node)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                a, d = self.value(node.operand)
                return self._checked(sympy.Mul(sympy.Integer(-1), a), d, node)
            if isinstance(node.op, ast.UAdd):
                return self.value(node.operand)
            op = "not" if isinstance(node.op, ast.Not) else "~"
            raise self.fail(f"unary operator '{op}'", node, "allowed operators: + - * / **")
        if isinstance(node, ast.Call):
            return self._call(node)
        if isinstance(node, ast.IfExp):
            body, d1 = self.value(node.body)
            cond, dc = self.condition(node.test)
            orelse, d2 = self.value(node.orelse)
            return self._checked(
                sympy.Piecewise((body, cond), (orelse, sympy.true)), max(d1, d2, dc), node
            )
        if isinstance(node, ast.Compare):
            raise self.fail(
                "comparison", node,
                "a comparison may only be the condition of 'a if cond else b' or of a "
                "Piecewise pair",
            )
        desc = _DESCRIPTIONS.get(type(node), f"construct {type(node).__name__}")
        raise self.fail(desc, node, "only numbers, names, + - * / **, sqrt/min/max and conditionals")

    def _name(self, node: ast.Name) -> tuple[sympy.Expr, int]:
        name = node.id
        if name == "v":
            return V_SYM, 1
        if name == "v1":
            return V1_SYM, 1
        if name in self.names:
            return self.names[name], 0
        if name in FUNCTION_NAMES:
            raise self.fail(
                f"function name {name!r} without a call", node,
                f"call it, e.g. {name}(v)" if name != "Piecewise"
                else "call it, e.g. Piecewise((v, v < 20), (20, True))",
            )
        raise self.fail(f"name {name!r}", node, self._allowed())

    def _binop(self, node: ast.BinOp) -> tuple[sympy.Expr, int]:
        op = type(node.op)
        if op not in _BINOPS:
            sym = _OTHER_BINOPS.get(op, op.__name__)
            raise self.fail(f"operator '{sym}'", node, "allowed operators: + - * / **")
        if op is ast.Pow:
            return self._pow(node)
        a, da = self.value(node.left)
        b, db = self.value(node.right)
        if op is ast.Add:
            out, deg = sympy.Add(a, b), max(da, db)
        elif op is ast.Sub:
            out, deg = sympy.Add(a, sympy.Mul(sympy.Integer(-1), b)), max(da, db)
        elif op is ast.Mult:
            out, deg = sympy.Mul(a, b), da + db
        else:  # Div
            if b == 0:
                raise self.fail_plain("is undefined (division by zero)", node)
            out, deg = sympy.Mul(a, sympy.Pow(b, sympy.Integer(-1))), da + db
        return self._checked(out, deg, node)

    def _pow(self, node: ast.BinOp) -> tuple[sympy.Expr, int]:
        rule = (
            f"the exponent of ** must be an integer literal n with |n| <= {MAX_EXPONENT}, "
            "or 1/2 (square root)"
        )
        e = self._literal(node.right)
        if e is None:
            raise self.fail("exponent", node.right, rule)
        base, d = self.value(node.left)
        if e.denominator == 1 and abs(e) <= MAX_EXPONENT:
            n = int(e)
            if n < 0 and base == 0:
                raise self.fail_plain("is undefined (division by zero)", node)
            return self._checked(sympy.Pow(base, sympy.Integer(n)), abs(n) * d, node)
        if abs(e) == _HALF:
            out = sympy.sqrt(base) if e > 0 else sympy.Pow(base, sympy.Rational(-1, 2))
            return self._checked(out, d, node)
        raise self.fail(f"exponent {_fmt(e)}", node.right, rule)

    def _call(self, node: ast.Call) -> tuple[sympy.Expr, int]:
        func = node.func
        if not isinstance(func, ast.Name):
            desc = _DESCRIPTIONS.get(type(func), type(func).__name__)
            raise self.fail(f"call of a {desc}", node, "only sqrt(...), min(...), max(...), Piecewise(...)")
        name = func.id
        if name not in FUNCTION_NAMES:
            if name in STATE_NAMES or name in self.names:
                raise self.fail(f"call of {name!r} (not a function)", node,
                                "allowed functions: " + ", ".join(FUNCTION_NAMES))
            raise self.fail(f"function {name!r}", node, self._allowed())
        for kw in node.keywords:
            what = f"keyword argument '{kw.arg}='" if kw.arg else "'**' argument"
            raise self.fail(what, kw if hasattr(kw, "lineno") else node, "pass arguments by position")
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise self.fail("starred argument '*'", a, "pass arguments one by one")
        args = node.args
        if name == "sqrt":
            if len(args) != 1:
                raise self.fail_plain(f"sqrt takes exactly 1 argument, got {len(args)},", node)
            a, d = self.value(args[0])
            return self._checked(sympy.sqrt(a), d, node)
        if name in ("min", "max"):
            if not 2 <= len(args) <= MAX_ARGS:
                raise self.fail_plain(
                    f"{name} takes 2 to {MAX_ARGS} arguments, got {len(args)},", node
                )
            vals = [self.value(a) for a in args]
            f = sympy.Min if name == "min" else sympy.Max
            # sympy's factoring may leave an unevaluated numeric node (min(max(2, v), max(3, v))
            # becomes Max(v, Min(2, 3))): rebuild every Min/Max so such nodes evaluate
            e = f(*[x for x, _ in vals]).replace(
                lambda x: isinstance(x, (sympy.Min, sympy.Max)), lambda x: type(x)(*x.args))
            return self._checked(e, max(d for _, d in vals), node)
        return self._piecewise(node)

    def _piecewise(self, node: ast.Call) -> tuple[sympy.Expr, int]:
        args = node.args
        if not 1 <= len(args) <= MAX_ARGS:
            raise self.fail_plain(f"Piecewise takes 1 to {MAX_ARGS} pairs, got {len(args)},", node)
        pieces = []
        deg = 0
        for i, pair in enumerate(args):
            if not (isinstance(pair, ast.Tuple) and len(pair.elts) == 2):
                raise self.fail(
                    "Piecewise argument that is not a pair (expr, cond)", pair,
                    "write Piecewise((a, v < 20), (b, True))",
                )
            expr, d = self.value(pair.elts[0])
            last = i == len(args) - 1
            c = pair.elts[1]
            if isinstance(c, ast.Constant) and c.value is True and type(c.value) is bool:
                if not last:
                    raise self.fail(
                        "condition True before the last pair", c,
                        "only the last Piecewise pair may have the condition True",
                    )
                cond, dc = sympy.true, 0
            else:
                if last:
                    raise self.fail_plain(
                        "the last Piecewise pair must be (expr, True) so the formula is "
                        "defined everywhere", c,
                    )
                cond, dc = self.condition(c)
            pieces.append((expr, cond))
            deg = max(deg, d, dc)
        return self._checked(sympy.Piecewise(*pieces), deg, node)

    def condition(self, node: ast.AST) -> tuple[sympy.Basic, int]:
        """Translate a condition: a (chained) comparison with <, <=, >, >=."""
        rule = "a condition must be a comparison with <, <=, >, >= (e.g. v < 20 or 0 <= v1 < v)"
        if not isinstance(node, ast.Compare):
            if isinstance(node, ast.Constant) and isinstance(node.value, bool):
                raise self.fail(f"constant condition {node.value!r}", node, rule)
            desc = _DESCRIPTIONS.get(type(node), f"{type(node).__name__} expression")
            raise self.fail(f"{desc} as a condition", node, rule)
        terms = [self.value(node.left)] + [self.value(c) for c in node.comparators]
        if any(t.has(sympy.Piecewise) for t, _ in terms):
            # sympy would rewrite such a condition through set algebra and simplify():
            # slow, and it reaches deep into the library; min/max inside are fine
            raise self.fail(
                "conditional inside a condition", node,
                "compare plain expressions (min/max allowed); nest the conditionals instead",
            )
        rels = []
        for i, op in enumerate(node.ops):
            if type(op) not in _CMPOPS:
                sym = _OTHER_CMPOPS.get(type(op), type(op).__name__)
                raise self.fail(f"comparison '{sym}'", node, "use <, <=, >, >=")
            rels.append(_CMPOPS[type(op)](terms[i][0], terms[i + 1][0]))
        return sympy.And(*rels), max(d for _, d in terms)


def _fmt(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"
