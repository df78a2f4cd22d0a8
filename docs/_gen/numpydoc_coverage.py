"""Count the public names whose docstrings lack the numpydoc sections they need (issue 12).

A public name is a function or class of a public module (no path part starting with ``_``
other than ``__init__``) listed in its ``__all__`` (or, without one, not starting with
``_``), and each public method (and ``__call__``) of such a class. A package's names
from its private modules (``trajectories/_lines.py``'s ``Line``, re-exported by
``trajectories/__init__.py``) are the package's, and a class's methods include those it
inherits from a private base class of the package (``FiveBar``'s kinematics). It needs:

* ``Parameters`` when it takes an argument (``self``/``cls`` aside; a class's are its
  ``__init__``'s, documented on the class or on ``__init__``);
* ``Returns`` (or ``Yields``) when its body returns a value or yields;
* ``Raises`` when its body raises an exception itself (a bare re-raise aside);
* ``Attributes`` (or ``Parameters``) when it is a dataclass or NamedTuple with fields.

Properties, enums and exception classes need nothing. Usage::

    PYTHONPATH=src python docs/_gen/numpydoc_coverage.py [--private] [--list] [PREFIX ...]

prints the count of public names and of those lacking a section (``--list``: each, with
what it lacks; ``PREFIX``: only modules whose dotted name, after ``closedchain.``, starts
with one of them; ``--private``: private modules too).
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import importlib
import inspect
import re
import sys
import textwrap
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "closedchain"
_RULE = re.compile(r"^\s*-{3,}\s*$")


def titles(doc: str | None) -> set[str]:
    """The section titles of a numpydoc docstring (a line underlined by dashes)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    return {lines[i].strip() for i in range(len(lines) - 1) if _RULE.match(lines[i + 1]) and lines[i].strip()}


def _body_needs(function) -> set[str]:
    """{'Returns', 'Raises'} as the function's own body returns a value / raises."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    except (OSError, TypeError, SyntaxError):
        return set()
    top = tree.body[0]
    needs = set()
    stack = list(ast.iter_child_nodes(top))
    while stack:  # not into nested functions or classes
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if (
            isinstance(node, ast.Return)
            and node.value is not None
            and not (isinstance(node.value, ast.Constant) and node.value.value is None)
        ):
            needs.add("Returns")
        elif isinstance(node, (ast.Yield, ast.YieldFrom)):
            needs.add("Returns")
        elif isinstance(node, ast.Raise) and node.exc is not None:
            needs.add("Raises")
        stack.extend(ast.iter_child_nodes(node))
    return needs


def _arguments(function) -> list[str]:
    try:
        parameters = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return []
    return [n for n in parameters if n not in ("self", "cls")]


def function_lacks(function) -> list[str]:
    have = titles(function.__doc__)
    if "Yields" in have:
        have.add("Returns")
    needs = _body_needs(function) | ({"Parameters"} if _arguments(function) else set())
    return sorted(needs - have)


def class_lacks(cls) -> list[str]:
    if issubclass(cls, (enum.Enum, BaseException)):
        return []
    have = titles(cls.__doc__)
    record = dataclasses.is_dataclass(cls) or hasattr(cls, "_fields")
    fields = (
        [f.name for f in dataclasses.fields(cls)]
        if dataclasses.is_dataclass(cls)
        else list(getattr(cls, "_fields", ()))
    )
    if "Parameters" in have:
        have.add("Attributes")  # a record documented by its constructor
    needs = {"Attributes"} if fields else set()
    init = vars(cls).get("__init__")
    if (
        init is not None
        and inspect.isfunction(init)
        and not record
        and not getattr(cls, "_is_protocol", False)
    ):
        have |= titles(init.__doc__)
        if _arguments(init):
            needs.add("Parameters")
        needs |= _body_needs(init) - {"Returns"}
    if "__post_init__" in vars(cls):
        needs |= _body_needs(vars(cls)["__post_init__"]) & {"Raises"}
    return sorted(needs - have)


def modules(private: bool = False):
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if (
            parts[-1] == "__main__"
            or not private
            and any(p.startswith("_") and p != "__init__" for p in parts)
        ):
            continue
        name = ".".join(("closedchain",) + parts).removesuffix(".__init__")
        yield name, importlib.import_module(name)


def _private(module_name: str) -> bool:
    return any(p.startswith("_") and not p.startswith("__") for p in module_name.split("."))


def is_own(member, module) -> bool:
    """Whether a module's member is its own: defined there or, for a package, in one of its
    private modules (a curated re-export)."""
    home = getattr(member, "__module__", None) or ""
    inside = home.removeprefix(module.__name__ + ".") if hasattr(module, "__path__") else home
    return home == module.__name__ or inside != home and inside.startswith("_")


def class_members(cls) -> dict:
    """{name: attribute} of a class's own namespace and of its private base classes of the
    package (a mixin in ``_x.py`` is documented with the public class it serves)."""
    found = {}
    for base in reversed(cls.__mro__):
        if base is cls or base.__module__.startswith("closedchain.") and _private(base.__module__):
            found.update(vars(base))
    return found


def public(module):
    """(qualified name, object, what it lacks) of each public name of a module."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        member = getattr(module, name, None)
        if not is_own(member, module):
            continue
        if inspect.isclass(member):
            yield f"{module.__name__}.{name}", class_lacks(member)
            for attribute, item in class_members(member).items():
                if attribute.startswith("_") and attribute != "__call__":
                    continue
                item = getattr(item, "__func__", item)
                if inspect.isfunction(item):
                    yield f"{module.__name__}.{name}.{attribute}", function_lacks(item)
        elif inspect.isfunction(member):
            yield f"{module.__name__}.{name}", function_lacks(member)


def main(argv: list[str]) -> int:
    private, listing = "--private" in argv, "--list" in argv
    prefixes = [a for a in argv if not a.startswith("--")]
    total, lacking = 0, []
    for name, module in modules(private):
        short = name.removeprefix("closedchain").lstrip(".")
        if prefixes and not any(short.startswith(p) for p in prefixes):
            continue
        for qualified, lacks in public(module):
            total += 1
            if lacks:
                lacking.append((qualified, lacks))
    if listing:
        for qualified, lacks in lacking:
            print(f"{qualified}: {', '.join(lacks)}")
    print(f"{len(lacking)} of {total} public names lack a numpydoc section they need")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
