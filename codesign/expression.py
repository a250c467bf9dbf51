"""Arithmetic expressions typed in scenario files: objectives such as
``integral((x - x_ref)**2)`` and input signals such as ``0.5*sin(3*t)``.

The text is parsed with Python's :mod:`ast` and every node of the tree is
checked against a short list: numbers, names, the operators ``+ - * / **
%``, unary ``+ -`` and calls of the functions in :data:`FUNCTIONS`.
Anything else (attribute access on objects, subscripts other than an FMU
array element, comprehensions, lambdas, keywords, strings, comparisons) is
refused with the position and the reason.  Names are resolved by the caller
(``x``, a dotted FMU name ``body.xcm`` or an array element ``A[2,1]`` each
count as one name).  Only the checked tree is compiled, into a function of
the names it uses, evaluated with no builtins: the text itself is never
passed to eval.
"""
from __future__ import annotations

import ast
import math
from dataclasses import dataclass

__all__ = ["ExpressionError", "Expression", "FUNCTIONS", "AGGREGATES", "compile_expression", "parse_objective",
           "ExpressionObjective"]

#: aggregates an objective may apply over the evaluation window
AGGREGATES = ("integral", "mean")
MAX_LENGTH = 2000
MAX_DEPTH = 60


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _sign(x):
    return (x > 0) - (x < 0)


#: functions an expression may call
FUNCTIONS = {
    "abs": abs, "sqrt": math.sqrt, "exp": math.exp, "log": math.log, "log10": math.log10,
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos, "atan": math.atan,
    "atan2": math.atan2, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "hypot": math.hypot,
    "min": min, "max": max, "clip": _clip, "sign": _sign,
}
_ARITY = {"atan2": (2, 2), "hypot": (2, 2), "min": (2, 8), "max": (2, 8), "clip": (3, 3)}
CONSTANTS = {"pi": math.pi}
_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Mod)
_UNARY = (ast.UAdd, ast.USub)


class ExpressionError(ValueError):
    """An expression that is not allowed or names something unknown."""


@dataclass(frozen=True)
class Expression:
    """A checked expression: ``fn(*values)`` with the values of ``names`` in order."""
    text: str
    names: tuple
    fn: object

    def __call__(self, *values):
        return self.fn(*values)


def _where(node):
    col = getattr(node, "col_offset", None)
    return f" at column {col + 1}" if col is not None else ""


def _dotted(node):
    """'a.b.c' for a chain of attribute access on a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _element(node):
    """'A[2,1]' for a subscript of a (dotted) name by whole numbers, else None."""
    base = _dotted(node.value)
    index = node.slice
    items = index.elts if isinstance(index, ast.Tuple) else [index]
    if base is None or not all(isinstance(i, ast.Constant) and type(i.value) is int for i in items):
        return None
    return f"{base}[{','.join(str(i.value) for i in items)}]"


class _Checker(ast.NodeTransformer):
    def __init__(self, text, resolve):
        self.text, self.resolve = text, resolve
        self.names = []
        self.depth = 0

    def fail(self, node, reason):
        shown = self.text if len(self.text) <= 80 else self.text[:60] + " ... " + self.text[-12:]
        raise ExpressionError(f"{shown!r}: {reason}{_where(node)}")

    def visit(self, node):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(node, "nested too deeply")
        try:
            return super().visit(node)
        finally:
            self.depth -= 1

    def variable(self, node, name):
        resolved = self.resolve(name)
        if resolved is None:
            if name in CONSTANTS:  # a variable of that name wins
                return ast.copy_location(ast.Constant(CONSTANTS[name]), node)
            self.fail(node, f"unknown name {name!r}")
        if resolved not in self.names:
            self.names.append(resolved)
        return ast.copy_location(ast.Name(id=f"_v{self.names.index(resolved)}", ctx=ast.Load()), node)

    def generic_visit(self, node):
        self.fail(node, f"{type(node).__name__.lower()} is not allowed (only numbers, names, + - * / ** %, "
                        f"and the functions {', '.join(sorted(FUNCTIONS))})")

    def visit_Expression(self, node):
        node.body = self.visit(node.body)
        return node

    def visit_Constant(self, node):
        if type(node.value) not in (int, float):
            self.fail(node, f"{node.value!r} is not a number")
        try:
            value = float(node.value)  # float arithmetic only
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            shown = f"{str(node.value)[:12]}... ({len(str(node.value))} digits)" if len(str(node.value)) > 20 \
                else str(node.value)
            self.fail(node, f"the number {shown} is beyond the largest float (about 1.8e308)")
        return ast.copy_location(ast.Constant(value), node)

    def visit_Name(self, node):
        if node.id.startswith("_"):
            self.fail(node, f"names may not start with an underscore ({node.id!r})")
        return self.variable(node, node.id)

    def visit_Attribute(self, node):
        name = _dotted(node)
        if name is None or any(part.startswith("_") for part in name.split(".")):
            self.fail(node, "attribute access is not allowed (a dotted name must be an FMU variable name)")
        return self.variable(node, name)

    def visit_Subscript(self, node):
        name = _element(node)
        if name is None:
            self.fail(node, "a subscript must be an array element by whole numbers, e.g. A[2,1]")
        return self.variable(node, name)

    def visit_BinOp(self, node):
        if not isinstance(node.op, _BINARY):
            self.fail(node, f"operator {type(node.op).__name__} is not allowed")
        node.left, node.right = self.visit(node.left), self.visit(node.right)
        return node

    def visit_UnaryOp(self, node):
        if not isinstance(node.op, _UNARY):
            self.fail(node, f"operator {type(node.op).__name__} is not allowed")
        node.operand = self.visit(node.operand)
        return node

    def visit_Call(self, node):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            self.fail(node, f"{what!r} is not a function an expression may call "
                            f"({', '.join(sorted(FUNCTIONS))})")
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            self.fail(node, f"{node.func.id}() takes plain positional arguments")
        lo, hi = _ARITY.get(node.func.id, (1, 1))
        if not lo <= len(node.args) <= hi:
            count = str(lo) if lo == hi else f"{lo} to {hi}"
            self.fail(node, f"{node.func.id}() takes {count} argument{'s' if hi > 1 else ''}, got {len(node.args)}")
        node.args = [self.visit(a) for a in node.args]
        return node


def _parse(text):
    if not isinstance(text, str) or not text.strip():
        raise ExpressionError("expected an expression (a non-empty string)")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        return ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"{text!r}: not a valid expression: {exc.msg}"
                              + (f" at column {exc.offset}" if exc.offset else "")) from None


def compile_expression(text_or_tree, resolve) -> Expression:
    """Checks and compiles an expression.

    ``resolve(name)`` returns the canonical name a name in the text stands
    for, or None if it is unknown (then ExpressionError names it)."""
    tree = _parse(text_or_tree) if isinstance(text_or_tree, str) else text_or_tree
    text = text_or_tree if isinstance(text_or_tree, str) else ast.unparse(tree)
    checker = _Checker(text, resolve)
    body = checker.visit(ast.Expression(body=tree.body if isinstance(tree, ast.Expression) else tree)).body
    args = ast.arguments(posonlyargs=[], args=[ast.arg(arg=f"_v{i}") for i in range(len(checker.names))],
                         kwonlyargs=[], kw_defaults=[], defaults=[])
    lam = ast.fix_missing_locations(ast.Expression(body=ast.Lambda(args=args, body=body)))
    code = compile(lam, "<expression>", "eval")
    fn = eval(code, {"__builtins__": {}, **FUNCTIONS})  # a checked tree of arithmetic only
    return Expression(text, tuple(checker.names), fn)


def parse_objective(text):
    """``integral(e)`` or ``mean(e)`` -> (aggregate, the text of e).

    The whole objective is one aggregate over the evaluation window; its
    argument e (the instantaneous index an inner loop sees) is any
    expression compile_expression accepts."""
    tree = _parse(text)
    body = tree.body
    if not (isinstance(body, ast.Call) and isinstance(body.func, ast.Name) and body.func.id in AGGREGATES):
        raise ExpressionError(f"{text!r}: an objective is one of {', '.join(a + '(...)' for a in AGGREGATES)} "
                              "over the evaluation window, e.g. integral((x - x_ref)**2)")
    if len(body.args) != 1 or body.keywords:
        raise ExpressionError(f"{text!r}: {body.func.id}() takes one expression")
    inner = body.args[0]
    _reject_nested_aggregates(text, inner)
    return body.func.id, ast.unparse(inner)


def _reject_nested_aggregates(text, node):
    for sub in ast.walk(node):
        if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Name) and sub.func.id in AGGREGATES:
            raise ExpressionError(f"{text!r}: {sub.func.id}() can only be the whole objective")


class ExpressionObjective:
    """J_inst = the integrand; the index is its integral (rectangle rule) or
    its mean over the evaluation window, like eqs 22 and 24."""

    def __init__(self, spec):
        """``spec``: a codesign.specs.ObjectiveSpec."""
        known = set(spec.names)
        self.spec = spec
        self.expression: Expression = compile_expression(spec.integrand, lambda n: n if n in known else None)
        self.MEASURED = self.expression.names
        self.sense = spec.sense
        self.integral = spec.aggregate == "integral"

    def __call__(self, *values):
        return self.expression.fn(*values)
