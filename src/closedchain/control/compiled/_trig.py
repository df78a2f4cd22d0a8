"""Algebraic rewriting of sin/cos of inverse trigonometric results in SX graphs.

The rule set of :func:`._rewrite.optimize`'s ``trig`` rule (and :func:`simplify_trigonometry`,
that rule alone): each exact in real arithmetic, with ``c`` in [-1, 1] where ``acos`` is real,

    cos(acos c) = c,                 sin(acos c) = sqrt((1 - c)(1 + c)),
    sin(atan2(y, x)) = y / r,        cos(atan2(y, x)) = x / r,   r = sqrt(x^2 + y^2),
    sin(-a) = -sin a,  cos(-a) = cos a, and the angle-sum formulas for a +- b

when both sides are themselves algebraic. In the plant's step it removes the closure's
inverse-kinematics angles entirely: they only ever enter through sines and cosines.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["Node", "TrigRules", "simplify_trigonometry"]

_UNARY = {ca.OP_SIN, ca.OP_COS}


@dataclass
class Node:
    """A rewritten value and its provenance: the op that made it, its argument nodes, its
    value if constant, and its rank (the defining instruction's index; -1 for constants)."""

    value: ca.SX
    op: int = -1
    args: tuple = ()
    constant: float | None = None
    rank: int | None = None


class TrigRules:
    """The trig rules with their memo (one instance per rewrite)."""

    def __init__(self):
        self._known: dict[int, tuple] = {}
        self._memo: dict[int, tuple] = {}

    def algebraic(self, node: Node) -> bool:
        """True if sin and cos of ``node`` need no transcendental call (memoized)."""
        key = node.value.element_hash()  # node address: kept alive by the memo entry
        if key not in self._known:
            if node.op in (ca.OP_ACOS, ca.OP_ATAN2):
                result = True
            elif node.op == ca.OP_NEG:
                result = self.algebraic(node.args[0])
            elif node.op in (ca.OP_ADD, ca.OP_SUB):
                result = self.algebraic(node.args[0]) and self.algebraic(node.args[1])
            else:
                result = False
            self._known[key] = (node.value, result)
        return self._known[key][1]

    def sincos(self, node: Node) -> tuple:
        key = node.value.element_hash()
        if key in self._memo:
            return self._memo[key][1]
        op, args = node.op, node.args
        if op == ca.OP_ACOS:
            c = args[0].value
            result = (ca.sqrt((1.0 - c) * (1.0 + c)), c)
        elif op == ca.OP_ATAN2:
            y, x = args[0].value, args[1].value
            inv_r = 1.0 / ca.sqrt(x * x + y * y)
            result = (y * inv_r, x * inv_r)
        elif op == ca.OP_NEG and self.algebraic(node):
            s, c = self.sincos(args[0])
            result = (-s, c)
        elif op in (ca.OP_ADD, ca.OP_SUB) and self.algebraic(node):
            (sa, ca_), (sb, cb) = self.sincos(args[0]), self.sincos(args[1])
            if op == ca.OP_ADD:
                result = (sa * cb + ca_ * sb, ca_ * cb - sa * sb)
            else:
                result = (sa * cb - ca_ * sb, ca_ * cb + sa * sb)
        else:
            result = (ca.sin(node.value), ca.cos(node.value))
        self._memo[key] = (node.value, result)
        return result

    def apply(self, op: int, args: tuple) -> Node | None:
        """The rewritten node of ``op(args)`` if a rule applies, else None."""
        if op in _UNARY and self.algebraic(args[0]):
            s, c = self.sincos(args[0])
            return Node(s if op == ca.OP_SIN else c)
        return None

    @staticmethod
    def track(op: int, args: tuple, node: Node) -> Node:
        """Provenance through ``+-1 * a`` (as in ``elbow_sign * acos(.)``): the product
        counts as ``a`` or ``-a`` for the rules."""
        if op == ca.OP_MUL:
            for sign, inner in ((args[0], args[1]), (args[1], args[0])):
                if sign.constant is not None and abs(sign.constant) == 1.0:
                    return (
                        Node(node.value, inner.op, inner.args)
                        if sign.constant == 1.0
                        else Node(node.value, ca.OP_NEG, (inner,))
                    )
        return node


def simplify_trigonometry(function: ca.Function) -> ca.Function:
    """``function`` with the trig rules alone applied (see the module docstring), then
    common subexpressions merged; inputs, outputs and their names are ``function``'s.

    Parameters
    ----------
    function : casadi.Function
        An SX function.

    Returns
    -------
    casadi.Function
    """
    from ._rewrite import optimize

    return optimize(function, ("trig",))
