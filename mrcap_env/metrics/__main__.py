"""`python -m mrcap_env.metrics [FILE]`: the metric reference as Markdown.

Without FILE it is printed; with FILE the table between the ``<!-- table:metrics -->`` and
``<!-- /table:metrics -->`` lines of FILE is replaced by it (e.g. docs/metrics.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

from mrcap_env.metrics.spec import markdown_reference

BEGIN, END = "<!-- table:metrics -->", "<!-- /table:metrics -->"


def with_reference(text: str) -> str:
    """`text` with the lines between the markers replaced by `markdown_reference()`."""
    head, begin, rest = text.partition(BEGIN + "\n")
    _, end, tail = rest.partition(END)
    if not begin or not end:
        raise ValueError(f"expected a {BEGIN} line and a later {END} line")
    return head + begin + markdown_reference() + end + tail


def main(argv: list[str]) -> int:
    if not argv:
        sys.stdout.write(markdown_reference())
        return 0
    path = Path(argv[0])
    path.write_text(with_reference(path.read_text(encoding="utf-8")), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
