"""lbm.node_model's formulas translated to C for the native kernel (lbm/native_step.c), at build time.

Each formula becomes a ``static inline`` C function of the same name and
arguments: ``prm`` is ``const Lattice *`` (``prm.x`` reads ``prm->x``),
the switches (node_model.SWITCHES) are ``int``, every other argument and
local is ``REAL``. A formula returning one value returns it; one returning
a tuple of names writes them through pointers appended to its arguments
(``name_out``), and a caller's ``a, b = f(...)`` passes ``&a, &b``.
Numbers become ``R(v)``, ``sqrt`` becomes ``SQRT``. Expressions are
written fully parenthesised in Python's own grouping, so the C evaluates
what the Python does in the same order. Anything outside node_model's
subset is refused with the formula and line named (NodeModelError).
"""

from __future__ import annotations

import ast
import inspect
import textwrap

from . import node_model

#: where native_step.c takes the translated formulas (after its Lattice struct, which they read)
MARKER = '#include "node_model.h"'

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_COMPARE = {ast.Gt: ">", ast.GtE: ">=", ast.Lt: "<", ast.LtE: "<=", ast.Eq: "==", ast.NotEq: "!="}
_FUNCTIONS = {"sqrt": "SQRT"}


class NodeModelError(ValueError):
    """A formula uses Python the translation does not take."""


class _Function:
    """One formula's C text."""

    def __init__(self, func, returns: dict):
        self.name = func.__name__
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
        ast.increment_lineno(tree, func.__code__.co_firstlineno - 1)  # lines of the file, in refusals
        self.node = tree.body[0]
        self.returns = returns  # name -> the tuple of names each earlier formula returns (None: one value)
        self.args = [a.arg for a in self.node.args.args]
        body = [s for s in self.node.body if not _is_docstring(s)]
        if (
            not body
            or not isinstance(body[-1], ast.Return)
            or any(isinstance(n, ast.Return) for s in body[:-1] for n in ast.walk(s))
        ):
            self._refuse(self.node, "needs exactly one return, its last statement")
        self.body, self.result = body[:-1], body[-1].value
        if isinstance(self.result, ast.Tuple):
            if not all(isinstance(e, ast.Name) for e in self.result.elts):
                self._refuse(self.result, "returns a tuple of names only")
            self.outputs = tuple(e.id for e in self.result.elts)
        else:
            self.outputs = None

    def _refuse(self, node, why: str):
        raise NodeModelError(f"node_model.{self.name}, line {getattr(node, 'lineno', '?')}: {why}")

    def c_text(self) -> str:
        params = []
        for a in self.args:
            params.append(
                "const Lattice *prm" if a == "prm" else f"{'int' if a in node_model.SWITCHES else 'REAL'} {a}"
            )
        params += [f"REAL *{o}_out" for o in self.outputs or ()]
        assigned = []
        for n in ast.walk(ast.Module(body=self.body, type_ignores=[])):
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store) and n.id not in self.args:
                if n.id not in assigned:
                    assigned.append(n.id)
        lines = [f"INLINE {'void' if self.outputs else 'REAL'} {self.name}({', '.join(params)}) {{"]
        if assigned:
            lines.append(f"    REAL {', '.join(assigned)};")
        for s in self.body:
            lines += self._statement(s, 1)
        if self.outputs:
            lines += [f"    *{o}_out = {o};" for o in self.outputs]
        else:
            lines.append(f"    return {self._expr(self.result)};")
        return "\n".join(lines + ["}"])

    def _statement(self, s, depth: int) -> list:
        pad = "    " * depth
        if isinstance(s, ast.Assign) and len(s.targets) == 1:
            target = s.targets[0]
            if isinstance(target, ast.Name):
                return [f"{pad}{target.id} = {self._expr(s.value)};"]
            if isinstance(target, ast.Tuple) and isinstance(s.value, ast.Call):
                call = s.value
                name = getattr(call.func, "id", None)
                if self.returns.get(name) is None or len(self.returns[name]) != len(target.elts):
                    self._refuse(s, f"unpacks {name or 'a call'}, which does not return as many names")
                outs = ", ".join(f"&{e.id}" for e in target.elts)
                return [f"{pad}{name}({', '.join(self._expr(a) for a in call.args)}, {outs});"]
        if isinstance(s, ast.AugAssign) and isinstance(s.target, ast.Name) and type(s.op) in _BINARY:
            return [f"{pad}{s.target.id} {_BINARY[type(s.op)]}= {self._expr(s.value)};"]
        if isinstance(s, ast.If):
            lines = [f"{pad}if ({self._expr(s.test)}) {{"]
            for t in s.body:
                lines += self._statement(t, depth + 1)
            if s.orelse:
                lines.append(f"{pad}}} else {{")
                for t in s.orelse:
                    lines += self._statement(t, depth + 1)
            return lines + [f"{pad}}}"]
        self._refuse(s, f"a statement the translation does not take ({type(s).__name__})")

    def _expr(self, e) -> str:
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) and not isinstance(e.value, bool):
            return f"R({float(e.value)!r})"
        if isinstance(e, ast.Name):
            return e.id
        if isinstance(e, ast.Attribute) and isinstance(e.value, ast.Name) and e.value.id == "prm":
            return f"prm->{e.attr}"
        if isinstance(e, ast.BinOp) and type(e.op) in _BINARY:
            return f"({self._expr(e.left)} {_BINARY[type(e.op)]} {self._expr(e.right)})"
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub):
            return f"(-{self._expr(e.operand)})"
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.Not):
            return f"(!{self._expr(e.operand)})"
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self._expr(v) for v in e.values) + ")"
        if isinstance(e, ast.Compare) and len(e.ops) == 1 and type(e.ops[0]) in _COMPARE:
            return f"({self._expr(e.left)} {_COMPARE[type(e.ops[0])]} {self._expr(e.comparators[0])})"
        if isinstance(e, ast.IfExp):
            return f"({self._expr(e.test)} ? {self._expr(e.body)} : {self._expr(e.orelse)})"
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and not e.keywords:
            name = e.func.id
            if name in _FUNCTIONS or (name in self.returns and self.returns[name] is None):
                return f"{_FUNCTIONS.get(name, name)}({', '.join(self._expr(a) for a in e.args)})"
            self._refuse(e, f"calls {name}, which is no one-value formula above it")
        self._refuse(e, f"an expression the translation does not take ({type(e).__name__})")


def _is_docstring(s) -> bool:
    return isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant) and isinstance(s.value.value, str)


def c_functions(formulas=None) -> str:
    """The C text of node_model's formulas (or ``formulas``), in their order."""
    returns: dict = {}
    out = ["/* lbm/node_model.py's formulas, translated by lbm/node_codegen.py: edit those, not this */"]
    for f in formulas or node_model.FORMULAS:
        fn = _Function(f, returns)
        out.append(fn.c_text())
        returns[fn.name] = fn.outputs
    return "\n\n".join(out) + "\n"


def with_formulas(source: str) -> str:
    """native_step.c's ``source`` with the formulas in place of its MARKER line."""
    if source.count(MARKER) != 1:
        raise NodeModelError(f"the C source must hold {MARKER!r} once, where the formulas go")
    return source.replace(MARKER, c_functions())
