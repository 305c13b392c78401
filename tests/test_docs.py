"""The README's promises about itself: its first lines are the two set-up commands, and
every file it (or a docstring) points to exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_first_lines_are_the_two_set_up_commands():
    block = README.split("```")[1].splitlines()
    assert block[0] == "bash"
    commands = [line.split("#")[0].strip() for line in block[1:] if line.strip()]
    assert commands == ["make demo", "make test"]
    targets = re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), flags=re.M)
    assert {"demo", "test"} <= set(targets)


def docs_names(text: str) -> set[str]:
    """The ``docs/...`` files that ``text`` names."""
    return set(re.findall(r"\b(docs/[\w./-]+\.(?:md|png|json))", text))


def linked_paths(text: str) -> set[str]:
    """Relative paths of markdown links and images, and every ``docs/...`` name."""
    links = re.findall(r"\]\(([^)#\s]+)\)", text)
    return {p for p in links if "://" not in p} | docs_names(text)


def test_every_file_the_readme_and_the_docs_link_exists():
    paths = linked_paths(README)
    assert "docs/decisions.md" in paths and "docs/benchmarks.md" in paths
    for doc in sorted((ROOT / "docs").glob("*.md")):
        # links inside docs/ are relative to docs/
        paths |= {p if p.startswith("docs/") else f"docs/{p}"
                  for p in linked_paths(doc.read_text())}
    assert "docs/induction-per-count.png" in paths
    assert sorted(p for p in paths if not (ROOT / p).resolve().is_file()) == []


def test_readme_and_docs_speak_to_users():
    """No history of how they were made, no paths outside the repository."""
    pattern = re.compile(r"session|/tmp/|the issue|\.\./shared|issue \d", re.I)
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        hits = [line for line in doc.read_text().splitlines() if pattern.search(line)]
        assert hits == [], doc.name
    assert len(README.splitlines()) <= 250


def test_every_docs_file_the_code_names_exists():
    named: set[str] = set()
    for path in [*ROOT.glob("deeprm/**/*.py"), *ROOT.glob("benchmarks/*.py")]:
        named |= docs_names(path.read_text())
    assert "docs/decisions.md" in named
    assert sorted(p for p in named if not (ROOT / p).is_file()) == []


def test_linked_paths_finds_what_is_missing():
    text = "see [the log](docs/no-such.md) and ![x](docs/a.png), `docs/b.json`, [w](https://x.y)"
    assert linked_paths(text) == {"docs/no-such.md", "docs/a.png", "docs/b.json"}
