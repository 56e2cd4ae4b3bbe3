"""The reference site's equations and code as a reader sees them: every display equation of the
docs becomes KaTeX's markup (pymdownx.arithmatex with mkdocs.yml's own settings, as `make docs`
renders it), a lone $ (a shell variable, a path) is never taken for math, and the site loads KaTeX and
the style sheet that wraps long code lines and keeps identifiers in table cells whole."""
from pathlib import Path

import markdown
import yaml

ROOT = Path(__file__).resolve().parent.parent


def _config():
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text())


def _arithmatex_options():
    for ext in _config()["markdown_extensions"]:
        if isinstance(ext, dict) and "pymdownx.arithmatex" in ext:
            return ext["pymdownx.arithmatex"]
    raise AssertionError("mkdocs.yml has no pymdownx.arithmatex")


def _html(text):
    return markdown.markdown(text, extensions=["tables", "pymdownx.arithmatex"],
                             extension_configs={"pymdownx.arithmatex": _arithmatex_options()})


def test_every_display_equation_of_the_docs_becomes_math_markup():
    pages = {p.name: p.read_text() for p in (ROOT / "docs").glob("*.md")}
    blocks = {name: text.count("\n$$\n") // 2 for name, text in pages.items()}
    assert blocks["laws.md"] == 7, blocks  # the chapter's laws in equations: [14.1] and six laws
    for name, text in pages.items():
        assert text.count("\n$$\n") % 2 == 0, f"{name}: an unclosed $$ block"
        html = _html(text)
        assert html.count('<div class="arithmatex">') == blocks[name], name
        assert "$$" not in html, name
    html = _html((ROOT / "docs" / "laws.md").read_text())
    assert r"\ddot e + K_d\, \dot e + K_p\, e = 0" in html  # [14.25], as written
    assert html.count('<span class="arithmatex">') >= 5  # inline \( \) math


def test_a_lone_dollar_is_not_math():
    html = _html("Set `$MOCOSIM_CACHE` or $MOCOSIM_CACHE and $(mktemp -d), costs $5 or $6.")
    assert "arithmatex" not in html and "$MOCOSIM_CACHE and $(mktemp -d)" in html


def test_the_site_loads_katex_and_the_style_that_keeps_code_readable():
    cfg = _config()
    js, css = cfg["extra_javascript"], cfg["extra_css"]
    assert any(s.endswith("katex.min.js") for s in js) and any(s.endswith("auto-render.min.js") for s in js)
    assert any(s.endswith("katex.min.css") for s in css)
    local = [s for s in js + css if not s.startswith("https://")]
    assert sorted(local) == ["css/extra.css", "js/katex.js"] and all((ROOT / "docs" / s).is_file() for s in local)
    init = (ROOT / "docs" / "js" / "katex.js").read_text()
    assert "renderMathInElement" in init and r'left: "\\("' in init and r'left: "\\["' in init
    style = (ROOT / "docs" / "css" / "extra.css").read_text()
    assert "white-space: pre-wrap" in style.split(".md-typeset pre > code", 1)[1].split("}", 1)[0]
    cell = style.split(".md-typeset table:not([class]) code", 1)[1].split("}", 1)[0]
    assert "white-space: nowrap" in cell and "word-break: keep-all" in cell
