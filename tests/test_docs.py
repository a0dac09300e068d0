"""The README and the pages in docs/ hold together: every relative link and image resolves
to a file of the repository, and the README stays short enough to read first."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "frontend" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 260

FENCED = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")
# [text](target) and ![alt](target), with an optional "title" after the target
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)  # http:, https:, mailto:, …


def links(page: Path) -> list[str]:
    text = INLINE_CODE.sub("", FENCED.sub("", page.read_text(encoding="utf-8")))
    return LINK.findall(text)


def relative(target: str) -> str | None:
    """The file a link points to, or None for an external or same-page link."""
    if EXTERNAL.match(target) or target.startswith("#"):
        return None
    return target.split("#", 1)[0].split("?", 1)[0]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    assert page.is_file(), page
    broken = []
    for target in links(page):
        path = relative(target)
        if path is None:
            continue
        resolved = (page.parent / path).resolve()
        if not resolved.exists():
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: links to missing files: {broken}"


def test_the_pages_link_to_each_other():
    # The checks above would pass on pages without links; these have them.
    assert len(links(ROOT / "README.md")) >= 10
    readme_targets = {relative(t) for t in links(ROOT / "README.md")}
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"docs/{page.name}" in readme_targets, f"the README does not link to {page.name}"


def test_the_readme_is_short():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"


def test_the_link_finder_finds_links():
    sample = ("See [a](docs/a.md#x), ![img](docs/b.png \"title\"), [web](https://x.org),\n"
              "[mail](mailto:a@b.c), [here](#anchor) and `[not](code.md)`.\n"
              "```\n[also not](fenced.md)\n```\n")
    found = LINK.findall(INLINE_CODE.sub("", FENCED.sub("", sample)))
    assert found == ["docs/a.md#x", "docs/b.png", "https://x.org", "mailto:a@b.c", "#anchor"]
    assert [relative(t) for t in found] == ["docs/a.md", "docs/b.png", None, None, None]
