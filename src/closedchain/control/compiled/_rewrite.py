"""Generic rewriting of SX graphs before code generation: one walk over the instructions.

Used by the law, the step and the start functions (:func:`optimize`). Each rule is a
local identity of real arithmetic applied to whatever graph the model
produces (no model equation is restated here):

* ``trig`` - sin and cos of ``acos``/``atan2`` results, and of their sums, differences and
  negations, made algebraic (:mod:`._trig`);
* ``reciprocals`` - divisions by a denominator that several divisions share become one
  reciprocal and multiplications (``a / d, b / d -> r = 1 / d; a r, b r``; the adjugate
  inverses, the back substitutions and the forward-mode derivatives of quotients divide
  many values by one determinant or pivot), and a division by a constant c a
  multiplication by 1 / c (exact for a power of two, else within one rounding);
* ``commutative`` - the operands of + and * in a canonical order (their position in the
  graph), so that ``a * b`` and ``b * a`` merge in the common-subexpression elimination
  that follows (CasADi's ``cse`` does not see commutativity).

Results change by a few roundings per operation at most (tested against the numpy
reference to 1e-9 relative; the compiled loop stays within ~1e-13 of ``simulate``).
"""

from __future__ import annotations

from collections import Counter
from contextlib import contextmanager
from typing import cast

import casadi as ca

from ._trig import Node, TrigRules

__all__ = ["RULES", "optimize"]

#: Every rule, in the order :func:`rewrite` applies them to an instruction.
RULES = ("trig", "reciprocals", "commutative")
_COMMUTATIVE = {ca.OP_ADD, ca.OP_MUL}


def _shared_denominators(function: ca.Function) -> set[int]:
    """Instructions (by index) whose value is the denominator of more than one division."""
    defined = [-1] * function.sz_w()
    uses: Counter = Counter()
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        if op == ca.OP_OUTPUT:
            continue
        if op == ca.OP_DIV:
            uses[defined[function.instruction_input(k)[1]]] += 1
        defined[function.instruction_output(k)[0]] = k
    return {k for k, count in uses.items() if count > 1}


@contextmanager
def _no_simplification():
    """CasADi folds ``a * (1 / d)`` back into ``a / d`` when it builds (and when its CSE
    rebuilds) a product; off while the reciprocal products and the function are built."""
    previous = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(previous)


def optimize(function: ca.Function, rules=RULES, *, options: dict | None = None) -> ca.Function:
    """``function`` (an SX function) with ``rules`` (a subset of :data:`RULES`) applied,
    then common subexpressions merged; same inputs, outputs and names. ``options``: more
    CasADi function options for the result (e.g. ``never_inline``).

    Parameters
    ----------
    function : casadi.Function
        An SX function.
    rules : iterable of str
        Some of :data:`RULES`.
    options : dict, optional
        CasADi function options.

    Returns
    -------
    casadi.Function

    Raises
    ------
    ValueError
        A rule not in :data:`RULES`.
    """
    unknown = set(rules) - set(RULES)
    if unknown:
        raise ValueError(f"optimize: unknown rules {sorted(unknown)}; expected some of {RULES}")
    trig = TrigRules() if "trig" in rules else None
    shared = _shared_denominators(function) if "reciprocals" in rules else set()
    commutative = "commutative" in rules
    inputs = [ca.SX.sym(function.name_in(i), function.sparsity_in(i)) for i in range(function.n_in())]
    outputs = [ca.SX(function.sparsity_out(i)) for i in range(function.n_out())]
    # each slot is written before it is read (the instructions come in topological order)
    work: list[Node] = [None] * function.sz_w()  # type: ignore[list-item]
    reciprocal: dict[int, ca.SX] = {}  # defining instruction -> 1 / value
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        i_in, i_out = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = Node(inputs[i_in[0]].nz[i_in[1]], rank=k)
            continue
        if op == ca.OP_OUTPUT:
            outputs[i_out[0]].nz[i_out[1]] = work[i_in[0]].value
            continue
        if op == ca.OP_CONST:
            constant = function.instruction_constant(k)
            work[i_out[0]] = Node(ca.SX(constant), op, (), constant, rank=-1)
            continue
        args = tuple(work[i] for i in i_in)
        node = trig.apply(op, args) if trig is not None else None
        if node is None and op == ca.OP_DIV and (args[1].constant is not None or args[1].rank in shared):
            den = args[1]
            if den.constant is not None:
                factor = ca.SX(1.0 / den.constant) if den.constant != 0.0 else None
            else:  # a node in work has its rank (set below when it is made)
                rank = cast(int, den.rank)
                if rank not in reciprocal:
                    reciprocal[rank] = ca.SX.unary(ca.OP_INV, den.value)
                factor = reciprocal[rank]
            if factor is not None:
                with _no_simplification():
                    node = Node(args[0].value * factor)
        if node is None:
            if len(args) == 1:
                value = ca.SX.unary(op, args[0].value)
            elif len(args) == 2:
                a, b = args
                if commutative and op in _COMMUTATIVE and b.rank < a.rank:  # type: ignore[operator]
                    a, b = b, a
                value = ca.SX.binary(op, a.value, b.value)
            else:  # pragma: no cover - SX functions have no other instruction kinds
                raise ValueError(f"optimize: unsupported instruction {op}")
            node = Node(value, op, args)
            if trig is not None:
                node = trig.track(op, args, node)
        if node.rank is None:
            node.rank = k
        work[i_out[0]] = node
    names_in = [function.name_in(i) for i in range(function.n_in())]
    names_out = [function.name_out(i) for i in range(function.n_out())]
    with _no_simplification():
        return ca.Function(
            function.name(), inputs, outputs, names_in, names_out, {"cse": True, **(options or {})}
        )
