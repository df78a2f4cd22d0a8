"""Operation counts of SX functions by kind (arithmetic, transcendental, logic)."""

from __future__ import annotations

import functools

import casadi as ca

_ARITHMETIC = {"ADD", "SUB", "MUL", "DIV", "NEG", "SQ", "TWICE", "INV", "FABS", "FMIN", "FMAX"}
_TRANSCENDENTAL = {
    "SIN",
    "COS",
    "TAN",
    "ASIN",
    "ACOS",
    "ATAN",
    "ATAN2",
    "SQRT",
    "EXP",
    "LOG",
    "POW",
    "CONSTPOW",
    "FMOD",
    "HYPOT",
    "SINH",
    "COSH",
    "TANH",
    "ERF",
}
_LOGIC = {"LT", "LE", "EQ", "NE", "NOT", "AND", "OR", "IF_ELSE_ZERO", "SIGN"}


@functools.cache
def _op_names() -> dict[int, str]:
    names: dict[int, str] = {}
    for attribute in sorted(dir(ca)):
        if attribute.startswith("OP_"):
            names.setdefault(getattr(ca, attribute), attribute[3:])
    return names


def operation_count(function: ca.Function) -> dict:
    """Operations of an SX function by kind: {'arithmetic', 'division', 'transcendental', ...}.

    ``by_op`` has every op name and count; ``arithmetic`` counts + - * / neg sq
    fabs fmin fmax (divisions also separately as ``division``); ``transcendental``
    counts sin cos atan2 acos sqrt fmod ...; ``logic`` comparisons and selects;
    inputs, outputs and constants are not operations.

    Parameters
    ----------
    function : casadi.Function
        An SX function.

    Returns
    -------
    dict
        Counts (int) by kind, "other", and "by_op" (op name to count, most frequent first).
    """
    names = _op_names()
    by_op: dict[str, int] = {}
    for k in range(function.n_instructions()):
        name = names.get(function.instruction_id(k), str(function.instruction_id(k)))
        by_op[name] = by_op.get(name, 0) + 1
    count: dict[str, int | dict[str, int]] = {
        "arithmetic": sum(v for k, v in by_op.items() if k in _ARITHMETIC),
        "division": by_op.get("DIV", 0) + by_op.get("INV", 0),
        "transcendental": sum(v for k, v in by_op.items() if k in _TRANSCENDENTAL),
        "logic": sum(v for k, v in by_op.items() if k in _LOGIC),
        "other": sum(
            v
            for k, v in by_op.items()
            if k not in _ARITHMETIC | _TRANSCENDENTAL | _LOGIC and k not in ("INPUT", "OUTPUT", "CONST")
        ),
    }
    count["by_op"] = dict(sorted(by_op.items(), key=lambda item: -item[1]))
    return count
