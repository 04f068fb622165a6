"""The result tables in README.md and docs/ are the ones the committed JSON renders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from training.experiments import docs_tables
from training.experiments.docs_tables import BLOCK, RESULTS, TABLES, markdown_files, render_blocks


def test_committed_docs_are_up_to_date_with_their_json() -> None:
    stale = docs_tables.update(markdown_files(), RESULTS, write=False)
    assert not stale, f"run `make docs`: {[str(p) for p in stale]} differ from docs/results/"


def test_every_table_appears_in_the_docs() -> None:
    shown = {m["name"] for path in markdown_files() for m in BLOCK.finditer(path.read_text())}
    assert shown == set(TABLES)


def _copy_docs(tmp_path: Path) -> list[Path]:
    files = []
    for path in markdown_files():
        if BLOCK.search(path.read_text()):
            copy = tmp_path / path.name
            shutil.copy(path, copy)
            files.append(copy)
    return files


def test_a_hand_edit_inside_a_table_is_caught(tmp_path: Path) -> None:
    files = _copy_docs(tmp_path)
    paper = next(p for p in files if p.name == "paper.md")
    text = paper.read_text()
    start = text.index("<!-- table:table1 -->")
    row = text.index("| FG (ours) |", start)
    paper.write_text(text[:row] + "| FG (ours) | 1.0 " + text[row + len("| FG (ours) | ") :])
    assert docs_tables.update(files, RESULTS, write=False) == [paper]
    docs_tables.update(files, RESULTS)
    assert docs_tables.update(files, RESULTS, write=False) == []


def test_a_changed_result_makes_its_table_stale(tmp_path: Path) -> None:
    results = tmp_path / "results"
    (results / "bench").mkdir(parents=True)
    for path in RESULTS.rglob("*.json"):
        target = results / path.relative_to(RESULTS)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.symlink_to(path)
    table1 = results / "bench" / "table1.json"
    data = json.loads(table1.read_text())
    data["rows"][0]["time_ms"] = 123.4
    table1.unlink()
    table1.write_text(json.dumps(data))
    files = _copy_docs(tmp_path)
    assert [p.name for p in docs_tables.update(files, results, write=False)] == ["paper.md"]
    assert "| FG (ours) | 123 |" in render_blocks(
        files[[p.name for p in files].index("paper.md")].read_text(), results
    )


def test_blocks_are_rendered_in_place_and_unknown_names_raise(tmp_path: Path) -> None:
    text = "before\n<!-- table:t -->\nold\n<!-- /table:t -->\nafter <!-- table:t --> inline\n"
    out = render_blocks(text, tmp_path, {"t": lambda _: "| new |"})
    assert (
        out
        == "before\n<!-- table:t -->\n| new |\n<!-- /table:t -->\nafter <!-- table:t --> inline\n"
    )
    with pytest.raises(KeyError, match="no such table"):
        render_blocks("<!-- table:nope -->\n<!-- /table:nope -->", tmp_path, {})


def test_check_exits_nonzero_when_stale(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    files = _copy_docs(tmp_path)
    paper = next(p for p in files if p.name == "paper.md")
    paper.write_text(paper.read_text().replace("| MPC-C G |", "| MPC-C G (edited) |", 1))
    monkeypatch.setattr(docs_tables, "markdown_files", lambda root=None: files)
    monkeypatch.setattr(docs_tables, "ROOT", tmp_path)
    assert docs_tables.main(["--check"]) == 1
    assert docs_tables.main([]) == 0
    assert docs_tables.main(["--check"]) == 0


def test_cli_reference_names_every_command_and_option() -> None:
    from training.cli.main import build_parser
    from training.experiments.docs_cli import subcommands

    page = (docs_tables.ROOT / "docs" / "cli.md").read_text()
    for name, _, _, sub in subcommands(build_parser()):
        assert f"#### `mrcap {name}`" in page, name
        for action in sub._actions:
            for option in action.option_strings:
                assert option in ("-h", "--help") or f"`{option}`" in page, (name, option)


def test_cli_reference_follows_the_parser() -> None:
    import argparse

    from training.experiments.docs_cli import render_cli

    parser = argparse.ArgumentParser(prog="mrcap")
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", aliases=["go"], help="run it")
    run.add_argument("file", metavar="FILE|ID", help="what to run")
    run.add_argument("--out", required=True, help="folder [none]")
    run.add_argument("--world", choices=("a", "b"), default="a", help="which world [a]")
    run.add_argument("--fast", action="store_true", help="skip checks")
    page = render_cli(parser)
    assert "#### `mrcap run` (also `go`)" in page and "Run it." in page
    assert "mrcap run [options] --out OUT FILE|ID\n" in page
    assert "| `FILE\\|ID` |  | what to run |" in page
    assert "| `--world` | `a`, `b` | which world [a] |" in page
    assert "| `--fast` |  | skip checks |" in page
