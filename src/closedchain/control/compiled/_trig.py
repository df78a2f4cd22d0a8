"""Algebraic rewriting of sin/cos of inverse trigonometric results in SX graphs."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

_UNARY = {ca.OP_SIN, ca.OP_COS}


@dataclass
class _Node:
    """Provenance of a rewritten value: the op that made it and its argument nodes."""

    value: ca.SX
    op: int = -1
    args: tuple = ()
    constant: float | None = None


def simplify_trigonometry(function: ca.Function) -> ca.Function:
    """Rewrite an SX function with sin/cos of inverse trig results made algebraic.

    Rules (each exact in real arithmetic; ``c`` in [-1, 1] where ``acos`` is real):
    ``cos(acos c) = c``, ``sin(acos c) = sqrt((1 - c)(1 + c))``,
    ``sin(atan2(y, x)) = y / r``, ``cos(atan2(y, x)) = x / r`` with r = sqrt(x^2 + y^2),
    ``sin(-a) = -sin a``, and the angle-sum formulas for ``a +- b`` when both
    sides are themselves algebraic. Everything else is copied op by op, then
    common subexpressions are merged again. Inputs, outputs and their names
    are those of ``function``.
    """
    inputs = [ca.SX.sym(function.name_in(i), function.sparsity_in(i))
              for i in range(function.n_in())]
    outputs = [ca.SX(function.sparsity_out(i)) for i in range(function.n_out())]
    work: list[_Node | None] = [None] * function.sz_w()
    memo: dict[int, tuple] = {}

    known: dict[int, tuple] = {}

    def algebraic(node: _Node) -> bool:
        """True if sin and cos of ``node`` need no transcendental call (memoized)."""
        key = node.value.element_hash()
        if key not in known:
            if node.op in (ca.OP_ACOS, ca.OP_ATAN2):
                result = True
            elif node.op == ca.OP_NEG:
                result = algebraic(node.args[0])
            elif node.op in (ca.OP_ADD, ca.OP_SUB):
                result = algebraic(node.args[0]) and algebraic(node.args[1])
            else:
                result = False
            known[key] = (node.value, result)
        return known[key][1]

    def sincos(node: _Node) -> tuple:
        key = node.value.element_hash()     # node address: kept alive by the memo entry
        if key in memo:
            return memo[key][1]
        op, args = node.op, node.args
        if op == ca.OP_ACOS:
            c = args[0].value
            result = (ca.sqrt((1.0 - c) * (1.0 + c)), c)
        elif op == ca.OP_ATAN2:
            y, x = args[0].value, args[1].value
            inv_r = 1.0 / ca.sqrt(x * x + y * y)
            result = (y * inv_r, x * inv_r)
        elif op == ca.OP_NEG and algebraic(node):
            s, c = sincos(args[0])
            result = (-s, c)
        elif op in (ca.OP_ADD, ca.OP_SUB) and algebraic(node):
            (sa, ca_), (sb, cb) = sincos(args[0]), sincos(args[1])
            if op == ca.OP_ADD:
                result = (sa * cb + ca_ * sb, ca_ * cb - sa * sb)
            else:
                result = (sa * cb - ca_ * sb, ca_ * cb + sa * sb)
        else:
            result = (ca.sin(node.value), ca.cos(node.value))
        memo[key] = (node.value, result)
        return result

    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        i_in, i_out = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = _Node(inputs[i_in[0]].nz[i_in[1]])
        elif op == ca.OP_OUTPUT:
            outputs[i_out[0]].nz[i_out[1]] = work[i_in[0]].value
        elif op == ca.OP_CONST:
            value = function.instruction_constant(k)
            work[i_out[0]] = _Node(ca.SX(value), op, (), value)
        else:
            args = tuple(work[i] for i in i_in)
            if op in _UNARY and algebraic(args[0]):
                s, c = sincos(args[0])
                work[i_out[0]] = _Node(s if op == ca.OP_SIN else c)
            elif len(args) == 1:
                work[i_out[0]] = _Node(ca.SX.unary(op, args[0].value), op, args)
            elif len(args) == 2:
                work[i_out[0]] = _Node(ca.SX.binary(op, args[0].value, args[1].value), op, args)
            else:  # pragma: no cover - SX functions have no other instruction kinds
                raise ValueError(f"simplify_trigonometry: unsupported instruction {op}")
            if op == ca.OP_MUL:   # +-1 * a, as in elbow_sign * acos(.)
                for sign, inner in ((args[0], args[1]), (args[1], args[0])):
                    if sign.constant is not None and abs(sign.constant) == 1.0:
                        value = work[i_out[0]].value
                        work[i_out[0]] = (_Node(value, inner.op, inner.args)
                                          if sign.constant == 1.0 else
                                          _Node(value, ca.OP_NEG, (inner,)))
                        break
    names_in = [function.name_in(i) for i in range(function.n_in())]
    names_out = [function.name_out(i) for i in range(function.n_out())]
    return ca.Function(function.name(), inputs, outputs, names_in, names_out, {"cse": True})
