"""MkDocs hooks of the closedchain site (``hooks:`` in mkdocs.yml).

* Sphinx roles left in docstrings (``:func:`closedchain.x.f```) become cross-references.
* Math is rendered at build time: ``pymdownx.arithmatex`` (generic mode) marks each
  formula, and :func:`on_page_content` replaces it with MathML from ``latex2mathml``,
  which every current browser draws natively. No script, no font and no CDN is needed,
  so the site works offline.
* :func:`on_post_build` scans every HTML file of the build for scripts, style sheets,
  fonts and images loaded from ``http(s)://`` or ``//`` and fails the build (``mkdocs
  build`` exits non-zero) naming the file and the address.
"""

from __future__ import annotations

import html
import logging
import re
from pathlib import Path

log = logging.getLogger("mkdocs.hooks.closedchain")

_BLOCK = re.compile(r'<div class="arithmatex">\s*\\\[(.*?)\\\]\s*</div>', re.S)
_INLINE = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)

#: Tags and attributes that load a resource when the page is shown.
REMOTE = re.compile(
    r"<(script|link|img|source|iframe|video|audio|embed)\b[^>]*?\b(src|href|srcset)\s*=\s*"
    r'["\']?\s*((?:https?:)?//[^"\'\s>]+)',
    re.I,
)
CSS_REMOTE = re.compile(r'(@import\s+(?:url\()?|url\()\s*["\']?((?:https?:)?//[^"\')\s]+)', re.I)


class MathError(Exception):
    pass


def to_mathml(latex: str, *, display: bool) -> str:
    """MathML of one formula (latex2mathml), display or inline."""
    from latex2mathml.converter import convert  # the docs extra; not needed to scan

    source = html.unescape(latex).strip()
    try:
        mathml = convert(source, display="block" if display else "inline")
    except Exception as error:  # latex2mathml raises many kinds
        raise MathError(f"cannot render {source!r}: {error}") from error
    # a matrix's brackets stretch to its height (latex2mathml leaves them plain)
    mathml = re.sub(
        r"<mo>(&#x0005B;|&#x00028;)</mo><mtable",
        r'<mo stretchy="true" fence="true" form="prefix">\1</mo><mtable',
        mathml,
    )
    return re.sub(
        r"</mtable><mo>(&#x0005D;|&#x00029;)</mo>",
        r'</mtable><mo stretchy="true" fence="true" form="postfix">\1</mo>',
        mathml,
    )


#: A Sphinx role left in a docstring (the docstrings are prose, not yet numpydoc), as
#: mkdocstrings renders it: ":func:" before the name's <code>.
_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):<code>~?([\w.]+)</code>")


def _role(match) -> str:
    """A full name becomes a cross-reference (autorefs resolves it, and leaves plain text
    where the API reference does not render it); a relative one loses the role."""
    name = match.group(1)
    if name.startswith("closedchain."):
        return f'<autoref identifier="{name}" optional><code>{name}</code></autoref>'
    return f"<code>{name.lstrip('.')}</code>"


def on_page_content(content: str, page, config, files) -> str:
    content = _ROLE.sub(_role, content)

    def block(match):
        return f'<div class="math">{to_mathml(match.group(1), display=True)}</div>'

    def inline(match):
        return to_mathml(match.group(1), display=False)

    try:
        return _INLINE.sub(inline, _BLOCK.sub(block, content))
    except MathError as error:
        raise SystemExit(f"math on {page.file.src_path}: {error}") from None


def remote_references(site_dir: Path) -> list[str]:
    """'file: address' for every remote script, style sheet, font or image of the build
    (the HTML pages and the CSS files)."""
    found = []
    for path in sorted(site_dir.rglob("*")):
        if path.suffix not in (".html", ".css") or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        if path.suffix == ".html":
            found += [
                f"{path.relative_to(site_dir)}: <{m.group(1)} {m.group(2)}={m.group(3)}>"
                for m in REMOTE.finditer(text)
            ]
        found += [f"{path.relative_to(site_dir)}: {m.group(2)}" for m in CSS_REMOTE.finditer(text)]
    return found


def on_post_build(config) -> None:
    remote = remote_references(Path(config["site_dir"]))
    if remote:
        raise SystemExit(
            "the site loads remote resources (it must build and work offline):\n  " + "\n  ".join(remote[:20])
        )
    log.info("offline check: no remote scripts, styles, fonts or images")
