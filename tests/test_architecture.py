"""The package's layering, read from the source (ast), not from running it.

Imports flow one way: interfaces -> analysis -> simulation -> control -> model
(``trajectories`` sits with the model: it describes desired motion and knows
no controller). ``errors`` and ``_checks`` are shared by every layer. Below the
interfaces nothing touches plotting, argument parsing or progress bars, and
every module stays small (the brief: under ~400 lines).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "closedchain"
#: Layer rank of each part of the package; a module may import ranks <= its own.
RANKS = {
    "errors": -1,
    "_checks": -1,
    "_casadi_setup": -1,
    "_types": -1,
    "_children": -1,
    "_files": -1,
    "model": 0,
    "trajectories": 0,
    "trajectories3d": 0,
    "control": 1,
    "simulation": 2,
    "analysis": 3,
    "interfaces": 4,
    "__init__": 5,
    "__main__": 5,
}
#: Modules only the interfaces may import (plotting, argv, progress output).
INTERFACE_ONLY = ("matplotlib", "argparse", "tqdm")
MAX_LINES = 400
MODULES = sorted(PACKAGE.rglob("*.py"))


def _part(path: Path) -> str:
    """The layer a file belongs to: its first folder under the package, or its stem."""
    relative = path.relative_to(PACKAGE)
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def _imports(path: Path) -> list[tuple[str, int]]:
    """(absolute dotted name, line) of every import in ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ["closedchain", *path.relative_to(PACKAGE).parent.parts]
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.append((module, node.lineno))
    return names


def test_the_scan_sees_the_package():
    """Guards the tests below against passing vacuously (e.g. a moved source tree)."""
    assert len(MODULES) > 40
    assert {_part(path) for path in MODULES} <= set(RANKS)
    fivebar = {name for name, _ in _imports(PACKAGE / "model" / "fivebar.py")}
    assert {"closedchain.model.arm", "closedchain.errors", "numpy"} <= fivebar  # ., .., plain
    sweep_cli = {name for name, _ in _imports(PACKAGE / "interfaces" / "sweep_cli.py")}
    assert {"closedchain.analysis.sweep", "tqdm"} <= sweep_cli


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_flow_one_way(path):
    rank = RANKS[_part(path)]
    for name, line in _imports(path):
        parts = name.split(".")
        if parts[0] != "closedchain" or len(parts) < 2:
            continue
        target = parts[1]
        assert RANKS[target] <= rank, (
            f"{path.relative_to(PACKAGE)}:{line} imports {name} (layer {target}, above {_part(path)})"
        )


@pytest.mark.parametrize(
    "path",
    [p for p in MODULES if _part(p) not in ("interfaces", "__main__")],
    ids=lambda p: str(p.relative_to(PACKAGE)),
)
def test_nothing_below_the_interfaces_plots_or_parses_argv(path):
    source = path.read_text(encoding="utf-8")
    for name, line in _imports(path):
        assert name.split(".")[0] not in INTERFACE_ONLY, f"{path.relative_to(PACKAGE)}:{line} imports {name}"
    assert "sys.argv" not in source, f"{path.relative_to(PACKAGE)} reads sys.argv"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_stay_small(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(PACKAGE)}: {lines} lines > {MAX_LINES}"


BENCHMARKS = PACKAGE.parents[1] / "benchmarks"


def test_benchmarks_use_only_public_names():
    """Issue 12: the benchmarks call closedchain through public names only (no
    ``module._private`` attribute, no ``from closedchain... import _x``, no private
    module), and the compiled package re-exports none; the C micro-benchmark is a file of
    its own (micro_ops.c), not a string in a script."""
    scripts = sorted(BENCHMARKS.glob("*.py"))
    assert len(scripts) >= 4
    for path in scripts:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        modules = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("closedchain"):
                assert not any(part.startswith("_") for part in node.module.split(".")), (
                    f"{path.name}:{node.lineno} imports the private module {node.module}"
                )
                for alias in node.names:
                    assert not alias.name.startswith("_"), f"{path.name}:{node.lineno} {alias.name}"
                    modules.add(alias.asname or alias.name)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("closedchain"):
                        modules.add((alias.asname or alias.name).split(".")[0])
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and isinstance(node.value, ast.Name)
                and node.value.id in modules
            ):
                raise AssertionError(f"{path.name}:{node.lineno} {node.value.id}.{node.attr}")
        assert "#include" not in path.read_text(encoding="utf-8"), path.name
    assert (BENCHMARKS / "micro_ops.c").read_text().count("#include") >= 1
    compiled = ast.parse((PACKAGE / "control" / "compiled" / "__init__.py").read_text())
    exported = [
        alias.asname or alias.name
        for node in ast.walk(compiled)
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    ]
    assert exported and not [name for name in exported if name.startswith("_")]
