"""docs/index.md (the site's home page) from the README, its links made relative to docs/:
one text, kept in one place (`make docs` runs this before mkdocs)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

readme = (ROOT / "README.md").read_text()
index = readme.replace("](docs/", "](").replace("(see `LICENSE`)", "(see `LICENSE` in the repository)")
index = index.replace("The reference lives in `docs/` (a site: `make docs`, then open `site/index.html`), starting "
                      "with [Getting started](getting-started.md):", "The reference, starting with [Getting started]"
                      "(getting-started.md):")
(ROOT / "docs" / "index.md").write_text("<!-- generated from README.md by scripts/docs_index.py -->\n" + index)
