"""The documentation's own consistency: no citation of the external reference notes (a file
outside the repository that a user cannot read), and every ``docs/<file>.md#<anchor>`` or
``model.md#<anchor>`` link in the tree points to an existing file and heading."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = (".py", ".md", ".toml", ".txt")
# Built from parts so that this file does not match itself.
FORBIDDEN = ("NOTES" + ".md", "NOTES" + " §")

DOCS_LINK = re.compile(r"docs/([\w.-]+\.md)#([\w-]+)")
MODEL_LINK = re.compile(r"(?<![\w./-])(model\.md)#([\w-]+)")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")


def text_files() -> list[Path]:
    """Tracked text files plus untracked ones git does not ignore (work in progress counts)."""
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = []
    for name in sorted(set(out.splitlines())):
        p = ROOT / name
        if (p.suffix in TEXT_SUFFIXES or p.name == "Makefile") and p.is_file():
            files.append(p)
    assert files
    return files


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a heading's text: inline markup dropped, lowercase, every character
    that is not a letter, digit, space, hyphen or underscore removed, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.replace("`", "").lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    """Every heading anchor of a Markdown file (repeated headings get -1, -2, ...)."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    in_fence = False
    for line in md.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        m = None if in_fence else HEADING.match(line)
        if not m:
            continue
        a = github_anchor(m.group(2))
        n = seen.get(a, 0)
        seen[a] = n + 1
        out.add(a if n == 0 else f"{a}-{n}")
    return out


def links(text: str) -> list[tuple[str, str]]:
    """``(file under docs/, anchor)`` of every checked link in ``text``."""
    return [(m.group(1), m.group(2)) for rx in (DOCS_LINK, MODEL_LINK) for m in rx.finditer(text)]


def broken_links(files: list[Path], root: Path = ROOT) -> list[str]:
    """One line per link whose file under ``root/docs`` or heading does not exist."""
    cache: dict[str, set[str] | None] = {}
    bad = []
    for p in files:
        text = p.read_text(encoding="utf-8", errors="replace")
        for name, anchor in links(text):
            if name not in cache:
                target = root / "docs" / name
                cache[name] = anchors(target) if target.is_file() else None
            where = p.relative_to(root)
            if cache[name] is None:
                bad.append(f"{where}: docs/{name}#{anchor}: no file docs/{name}")
            elif anchor not in cache[name]:
                bad.append(f"{where}: docs/{name}#{anchor}: no such heading in docs/{name}")
    return bad


def test_no_citation_of_the_external_notes():
    hits = []
    for p in text_files():
        for k, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if any(f in line for f in FORBIDDEN):
                hits.append(f"{p.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "cite docs/model.md instead of the external notes:\n" + "\n".join(hits)


def test_doc_links_point_to_existing_headings():
    files = text_files()
    assert any(links(p.read_text(encoding="utf-8", errors="replace")) for p in files), "no doc links found"
    bad = broken_links(files)
    assert not bad, "broken documentation links:\n" + "\n".join(bad)


def test_anchor_rules_and_a_broken_link_is_caught(tmp_path):
    """The checker itself: GitHub's anchor rules, and a link to a missing heading or file fails."""
    assert github_anchor("EN 50367 acceptance") == "en-50367-acceptance"
    assert github_anchor("Truss element (droppers, `truss.py`)") == "truss-element-droppers-trusspy"
    assert github_anchor("2015 benchmark-like model") == "2015-benchmark-like-model"
    assert "filter-convention" in anchors(ROOT / "docs" / "model.md")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "model.md").write_text("# Title\n\n## Filter convention\n\n```\n## not a heading\n```\n")
    h = "#"  # the links below are spelt with it so that this file's own check skips them
    good = tmp_path / "good.py"
    good.write_text(f"# see docs/model.md{h}filter-convention and model.md{h}title.\n")
    bad = tmp_path / "bad.md"
    bad.write_text(f"[x](model.md{h}no-such-heading), docs/model.md{h}not-a-heading and docs/none.md{h}x\n")
    assert broken_links([good], tmp_path) == []
    assert len(broken_links([bad], tmp_path)) == 3
