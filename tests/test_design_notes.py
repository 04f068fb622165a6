"""Every section of docs/design-notes.md that the code points to exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
NOTES = ROOT / "docs" / "design-notes.md"
CITATION = re.compile(r'docs/design-notes\.md, "([^"]+)"')


def _citations() -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    folders = ("mrcap_env", "policies", "training", "tests", "benchmarks", "examples")
    for folder in folders:
        for path in sorted(p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".yaml")):
            text = re.sub(r"\n\s*#?\s*", " ", path.read_text(encoding="utf-8"))
            for title in CITATION.findall(text):
                found.setdefault(title, []).append(str(path.relative_to(ROOT)))
    return found


def test_cited_sections_exist() -> None:
    titles = {line[3:].strip() for line in NOTES.read_text(encoding="utf-8").splitlines()
              if line.startswith("## ")}  # fmt: skip
    cited = _citations()
    assert cited, "no code points to docs/design-notes.md"
    missing = {title: paths for title, paths in cited.items() if title not in titles}
    assert not missing, f"sections cited but absent from {NOTES.name}: {missing}"
