"""Every citation of the project's documentation points at a document and a section that exist.

The code, the README, the robot files and the tests cite ``docs/theory.md``, ``docs/model.md`` and
``docs/arcnet.md`` by section (``docs/theory.md §6.5``), by derived-formula label (``(D11)``), erratum
(``E14``) or weak point (``W4``). No citation may name a document outside the repository.
"""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = {name: ROOT / "docs" / name for name in ("theory.md", "model.md", "arcnet.md")}
CITING_SUFFIXES = {".py", ".md", ".yaml", ".urdf", ".toml", ".j2"}
CITATION = re.compile(r"docs/(theory|model|arcnet)\.md`?((?:(?:,| and) ?§\d+(?:\.\d+)?| ?§\d+(?:\.\d+)?)+)")
SECTION = re.compile(r"§(\d+(?:\.\d+)?)")
LABEL = re.compile(r"docs/theory\.md`? (?:\((D\d+)\)|(E\d+)|(W\d+))")
OLD_NAMES = re.compile(r"(?<![\w/])(theory|pa10_parameters|arcnet_pa10)\.md")


def _citing_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=False).stdout.split()
    files = [ROOT / f for f in listed] if listed else [p for p in ROOT.rglob("*") if ".git" not in p.parts]
    return [
        p
        for p in files
        if p.is_file() and p.suffix in CITING_SUFFIXES and "reports" not in p.relative_to(ROOT).parts[:1]
    ]


def _sections(document: Path) -> set[str]:
    headings = re.findall(r"^#{2,4} (\d+(?:\.\d+)?)[. ]", document.read_text(encoding="utf-8"), flags=re.M)
    return set(headings)


def _citations() -> list[tuple[str, str, str]]:
    found = []
    for path in _citing_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for match in CITATION.finditer(text):
            for section in SECTION.findall(match.group(2)):
                found.append((str(path.relative_to(ROOT)), f"{match.group(1)}.md", section))
    return found


def test_the_code_cites_the_documents_by_section():
    citations = _citations()
    assert len(citations) > 50  # the code cites its documentation throughout
    assert {document for _, document, _ in citations} == set(DOCS)


@pytest.mark.parametrize("document", sorted(DOCS))
def test_every_cited_section_exists(document):
    sections = _sections(DOCS[document])
    assert sections, document
    missing = sorted({(where, s) for where, d, s in _citations() if d == document and s not in sections})
    assert not missing, f"{document} has no section for: {missing}"


def test_every_cited_label_exists():
    theory = DOCS["theory.md"].read_text(encoding="utf-8")
    missing = []
    for path in _citing_files():
        for derived, erratum, weak in LABEL.findall(path.read_text(encoding="utf-8", errors="replace")):
            if derived and f"({derived})" not in theory:
                missing.append((path.name, derived))
            if (erratum or weak) and f"**{erratum or weak}." not in theory:
                missing.append((path.name, erratum or weak))
    assert not missing


def test_no_citation_names_a_document_outside_the_repository():
    stale = []
    for path in _citing_files():
        if (path.parent.name == "docs" and path.parent.parent == ROOT) or path == Path(__file__).resolve():
            continue  # the documents themselves, and this test's own patterns
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if OLD_NAMES.search(line) or "shared/reference" in line:
                stale.append(f"{path.relative_to(ROOT)}:{number}")
    assert not stale
