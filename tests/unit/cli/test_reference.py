"""The generated reference pages (docs/reference/cli.md and config.md) are what the code says today, and the code
says something about every option and every setting."""

from __future__ import annotations

import difflib
import re
from pathlib import Path

import pytest

from exotask.cli import reference

ROOT = Path(__file__).resolve().parents[3]
FOLDER = ROOT / "docs" / "reference"
RENDER = {reference.CLI_PAGE: reference.render_cli, reference.CONFIG_PAGE: reference.render_config}


@pytest.fixture(scope="module")
def pages() -> dict[str, str]:
    return {name: render() for name, render in RENDER.items()}


@pytest.mark.parametrize("name", sorted(RENDER))
def test_the_reference_pages_in_the_docs_are_up_to_date(pages, name):
    path = FOLDER / name
    shown = path.relative_to(ROOT).as_posix()
    if not path.is_file():
        pytest.fail(f"{shown} is missing: write it with `{reference.COMMAND}`", pytrace=False)
    written = path.read_text(encoding="utf-8")
    if written != pages[name]:
        diff = list(difflib.unified_diff(written.splitlines(), pages[name].splitlines(), f"{shown} (in the docs)",
                                         f"{shown} (from the code)", n=0, lineterm=""))
        more = f"\n... and {len(diff) - 40} more diff lines" if len(diff) > 40 else ""
        pytest.fail(f"{shown} is stale (the code changed): regenerate it with `{reference.COMMAND}`\n"
                    + "\n".join(diff[:40]) + more, pytrace=False)


def test_every_option_and_argument_of_every_command_has_a_help_text():
    missing = reference.missing_help()
    assert not missing, "without a help text (typer.Option(..., help=...), a docstring):\n" + "\n".join(missing)


def test_every_key_of_every_settings_model_has_a_description():
    missing = reference.missing_descriptions()
    assert not missing, f"{len(missing)} settings without a Field(description=...):\n" + "\n".join(missing)


def _cells(row: str) -> int:
    """The cells of a markdown table row: its unescaped pipes outside code spans, less one."""
    plain = re.sub(r"`[^`]*`", "", row.replace("\\\\", "").replace("\\`", ""))
    return len(re.findall(r"(?<!\\)\|", plain)) - 1


@pytest.mark.parametrize("name", sorted(RENDER))
def test_every_table_row_has_as_many_cells_as_its_header(pages, name):
    bad, width = [], None
    for number, line in enumerate(pages[name].splitlines(), 1):
        if not line.startswith("|"):
            width = None
        elif width is None:
            width = _cells(line)
        elif _cells(line) != width:
            bad.append(f"{name}:{number}: {line}")
    assert not bad, "rows whose text breaks the table:\n" + "\n".join(bad)


def test_pages_mention_every_command_and_key_and_no_path_of_this_machine(pages):
    cli, config = pages[reference.CLI_PAGE], pages[reference.CONFIG_PAGE]
    for doc in reference.commands():
        assert f"`{doc.path}`" in cli
    assert "| `train.augment.rotate_deg` |" in config and "| `transfer.shots.contact.foot.still_s` |" in config
    assert "## `experiment`" in config and "## data.options per format" in config
    assert reference.COMMAND in cli and reference.COMMAND in config
    for text in (cli, config):
        assert str(ROOT) not in text and str(Path.home()) not in text


def test_text_with_markup_characters_stays_as_written_in_a_cell():
    assert reference.prose("a | b <out>*.csv, `x | y` _z_") == "a \\| b &lt;out&gt;\\*.csv, x \\| y \\_z_"
    assert reference.prose("one `unpaired") == "one \\`unpaired"
    assert reference.prose("see :class:`~exotask.config.ExotaskConfig` and ``base:``") == (
        "see `ExotaskConfig` and `base:`")
    assert reference.code("a|b") == "a\\|b" and reference.code("") == reference.NONE


def test_write_puts_both_pages_in_the_folder(tmp_path, pages, monkeypatch):
    monkeypatch.setattr(reference, "pages", lambda: dict(pages))
    written = reference.write(tmp_path / "reference")
    assert [p.name for p in written] == sorted(RENDER, key=[reference.CLI_PAGE, reference.CONFIG_PAGE].index)
    assert all(p.read_text(encoding="utf-8") == pages[p.name] for p in written)
