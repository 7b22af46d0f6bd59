"""Every citation in the package resolves in the repository: docs/notes.md, docs/contract.md."""

from __future__ import annotations

import re
from pathlib import Path

import cvatool

PACKAGE = Path(cvatool.__file__).parent
DOCS = PACKAGE.parent / "docs"
NOTE = re.compile(r"docs/notes\.md,? notes? (\d+(?:(?:, | and )\d+)*)")
SECTION = re.compile(r"docs/contract\.md``?,? section (\d)")


def _sources() -> dict[Path, str]:
    return {p: p.read_text() for p in PACKAGE.rglob("*.py")}


def _headings(path: Path) -> set[str]:
    return {m.group(1) for m in re.finditer(r"^## (\d+)\. ", path.read_text(), re.M)}


def test_cited_notes_and_contract_sections_exist() -> None:
    notes, sections = _headings(DOCS / "notes.md"), _headings(DOCS / "contract.md")
    cited_notes: set[str] = set()
    cited_sections: set[str] = set()
    for text in _sources().values():
        flat = " ".join(text.split())
        for m in NOTE.finditer(flat):
            cited_notes |= set(re.findall(r"\d+", m.group(1)))
        cited_sections |= set(SECTION.findall(flat))
    assert cited_notes and cited_sections, "the scan found no citation: it is broken"
    assert cited_notes <= notes, cited_notes - notes
    assert cited_sections <= sections, cited_sections - sections


def test_no_citation_points_outside_the_repository() -> None:
    outside = re.compile(r"NOTES(\.md)? ?\d|\bissue \d|CONTRACT\.md|CONTRACT \d|\.\./shared")
    for path, text in _sources().items():
        for n, line in enumerate(text.splitlines(), 1):
            assert not outside.search(line), f"{path.relative_to(PACKAGE)}:{n}: {line.strip()}"
