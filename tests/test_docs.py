"""The documentation site: its navigation covers every shipped scenario and every command,
the theory page's equation links name real objects that the API reference renders, and
the offline check catches remote resources. Cheap: no site is built here (``make docs``
builds it, with ``--strict`` and the offline check of ``docs/_gen/hooks.py``)."""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest
import yaml

from closedchain.interfaces.cli import _parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
THEORY = (DOCS / "theory.md").read_text(encoding="utf-8")
LINK = re.compile(r"\]\[(closedchain(?:\.\w+)+)\]")
DISPLAY = re.compile(r"^\$\$\n(.*?)\n\$\$$", re.S | re.M)


def _nav_pages(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict):
        return [page for value in node.values() for page in _nav_pages(value)]
    return [page for item in node for page in _nav_pages(item)]


@pytest.fixture(scope="module")
def nav() -> list[str]:
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    return _nav_pages(config["nav"])


def _commands() -> list[str]:
    parser = _parser()
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sorted(subparsers.choices)


def test_nav_has_a_gallery_page_per_shipped_scenario(nav):
    scenarios = sorted(p.stem for p in (ROOT / "src/closedchain/scenarios").glob("*.toml"))
    assert len(scenarios) >= 7
    missing = [s for s in scenarios if f"gallery/{s}.md" not in nav]
    assert not missing, f"scenarios without a gallery page in mkdocs.yml's nav: {missing}"


def test_nav_has_a_tutorial_per_command(nav):
    commands = _commands()
    assert {"reproduce", "simulate", "validate", "compare", "sweep", "animate"} <= set(commands)
    for command in commands:
        page = f"tutorials/{command}.md"
        assert page in nav, f"command {command!r} has no tutorial in mkdocs.yml's nav"
        text = (DOCS / page).read_text(encoding="utf-8")
        assert f"generated/cli/{command}.txt" in text, f"{page} does not show `{command} --help`"
    assert "tutorials/own_mechanism.md" in nav


def test_committed_nav_pages_exist(nav):
    generated = ("gallery/", "results/")
    missing = [p for p in nav if not p.startswith(generated) and not (DOCS / p).is_file()]
    assert not missing


def _resolve(identifier: str):
    """The object a cross-reference names: the longest importable module, then attributes."""
    parts = identifier.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            module = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        target = module
        for name in parts[cut:]:
            target = getattr(target, name)  # AttributeError: a link to nothing
        return ".".join(parts[:cut]), target
    raise ImportError(identifier)


def test_theory_links_name_existing_objects_rendered_by_the_api_reference():
    links = sorted(set(LINK.findall(THEORY)))
    assert len(links) >= 40
    rendered = {
        line[4:].strip()
        for page in (DOCS / "api").glob("*.md")
        for line in page.read_text(encoding="utf-8").splitlines()
        if line.startswith("::: ")
    }
    for identifier in links:
        module, target = _resolve(identifier)
        assert target is not None, identifier
        assert module in rendered, f"{identifier}: module {module} is not in the API reference"
        if callable(target) and hasattr(target, "__module__") and not isinstance(target, type):
            home = getattr(target, "__module__", module)
            assert home == module, f"{identifier} is defined in {home}: link it there"


def test_every_theory_equation_links_to_its_function():
    blocks = list(DISPLAY.finditer(THEORY))
    assert len(blocks) >= 20
    for block, following in zip(blocks, blocks[1:] + [None]):
        after = THEORY[block.end() : following.start() if following else len(THEORY)]
        assert LINK.search(after), f"equation without a function link: {block.group(1)[:60]!r}"


@pytest.mark.skipif(
    importlib.util.find_spec("latex2mathml") is None, reason="latex2mathml is in the docs extra"
)
def test_theory_equations_render_to_mathml():
    hooks = _hooks()
    inline = re.findall(r"(?<![\$\\])\$([^\$\n]+?)\$", DISPLAY.sub("", THEORY))
    for latex in [b.group(1) for b in DISPLAY.finditer(THEORY)] + inline:
        assert "<math" in hooks.to_mathml(latex, display=True)


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "_gen" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_offline_check_finds_remote_scripts_styles_fonts_and_images(tmp_path):
    hooks = _hooks()
    (tmp_path / "index.html").write_text(
        '<script src="assets/app.js"></script><link rel="stylesheet" href="css/site.css">'
        '<a href="https://example.org/paper">a link is not a resource</a>'
        '<math xmlns="http://www.w3.org/1998/Math/MathML"></math>'
    )
    (tmp_path / "css").mkdir()
    (tmp_path / "css" / "site.css").write_text("a { background: url(data:image/png;base64,AA) }")
    assert hooks.remote_references(tmp_path) == []
    (tmp_path / "page.html").write_text(
        '<script src="https://cdn.example.org/katex.js"></script>'
        "<link href='//fonts.example.org/css?family=Roboto' rel=stylesheet>"
        '<img alt="x" src="http://example.org/a.png">'
    )
    (tmp_path / "css" / "font.css").write_text("@import url('https://fonts.example.org/x.css');")
    found = hooks.remote_references(tmp_path)
    assert len(found) == 4
    assert any("cdn.example.org/katex.js" in f and f.startswith("page.html") for f in found)
    assert any(f.startswith("css/font.css") for f in found)


def test_own_mechanism_tutorial_python_example_runs(capsys):
    """The tutorial's Python block builds the file's mechanism and tracks it: x, y, angle
    of relative degree 3 and one tension of degree 1, and a successful run."""
    text = (DOCS / "tutorials" / "own_mechanism.md").read_text(encoding="utf-8")
    block = text.split("## From Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(block, "own_mechanism.md", "exec"), {})
    status, degrees = capsys.readouterr().out.strip().split(" ", 1)
    assert status == "success"
    assert degrees == "(3, 3, 3, 1)"


def test_the_api_reference_renders_every_public_module():
    """A module added to a layer fails this test until its API page renders it (private
    ``_x.py`` modules stay out: they sit behind their package's curated names)."""
    package = ROOT / "src" / "closedchain"
    pages = "\n".join(path.read_text(encoding="utf-8") for path in (DOCS / "api").glob("*.md"))
    modules = [
        ".".join(("closedchain", *path.relative_to(package).with_suffix("").parts))
        for layer in ("model", "control", "simulation", "analysis")
        for path in sorted((package / layer).glob("*.py"))
        if not path.name.startswith("_")
    ]
    assert len(modules) > 40
    missing = [m for m in modules if f"::: {m}\n" not in pages + "\n"]
    assert not missing, f"not in docs/api/*.md: {missing}"


def test_every_public_name_has_the_numpydoc_sections_it_needs():
    """Issue 12's API reference: docs/_gen/numpydoc_coverage.py finds no public name of any
    public module lacking a section it needs (Parameters, Returns, Raises, Attributes); a
    new public function without them fails here, with its name and what it lacks."""
    path = Path(__file__).resolve().parents[1] / "docs" / "_gen" / "numpydoc_coverage.py"
    spec = importlib.util.spec_from_file_location("numpydoc_coverage", path)
    coverage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(coverage)
    lacking = [
        (name, lacks) for _, module in coverage.modules() for name, lacks in coverage.public(module) if lacks
    ]
    assert not lacking, f"public names lacking numpydoc sections: {lacking}"
