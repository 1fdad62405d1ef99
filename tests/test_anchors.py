"""The published Hopper anchors (oneshot.published) and chapter 7's table of them."""

import re
from pathlib import Path

import pytest

from oneshot import published
from oneshot.lab import anchors


def test_every_anchor_says_where_it_is_written_and_cites_a_paper() -> None:
    bib = Path(__file__).parents[1] / "book" / "references.bib"
    keys = set(re.findall(r"@\w+\{([^,]+),", bib.read_text()))
    for entry in published.HOPPER:
        assert entry.source and entry.note and entry.citation in keys, entry
        assert entry.demonstrations >= 0
        # a spread belongs to a number, and an approximate number is a number
        assert entry.return_std is None or entry.mean_return is not None, entry
        assert not entry.approximate or entry.mean_return is not None, entry


def test_anchor_finds_a_method_by_name_and_names_the_choices_otherwise() -> None:
    assert published.anchor("GAIL").env_steps == 501 * 50_000
    with pytest.raises(ValueError, match="'GAIL'"):
        published.anchor("PPO")


def test_the_table_holds_numbers_and_the_notes_hold_the_words() -> None:
    rows = [*published.HOPPER,
            anchors.book_row("GAIL", "Hopper-v5", 1, 1e6, 3500.04, None, "five seeds",
                             "tab-hopper-table")]
    table = anchors.anchors_markdown(rows).splitlines()
    assert table[0] == "| " + " | ".join(anchors.HEADER) + " |"
    assert table[1] == "| :--- | :--- | ---: | ---: | ---: | ---: |"
    cells = [[cell.strip() for cell in line.strip("|").split(" | ")] for line in table[2:]]
    assert len(cells) == len(rows)
    zoo, gail, _, fixed, valuedice, ours = cells
    assert zoo == ["TRPO (sb3-contrib) {cite:p}`raffin2020zoo`", "v3", "0", "1.00",
                   "3,618.4", "356.8"]
    assert gail[3:] == ["25.05", "", ""]  # settings only: no return
    assert fixed[1] == "" and fixed[4:] == ["≈ 1,000", ""]  # DAC names no version
    assert valuedice[3:] == ["", "", ""]
    assert ours == ["this book: GAIL", "v5", "1", "1.00", "3,500.0", ""]
    for row in cells:  # every numeric cell is a number, or blank
        for cell in row[2:]:
            assert re.fullmatch(r"(≈ )?[\d,]+(\.\d+)?|", cell), row

    notes = anchors.anchors_notes(rows).splitlines()
    assert len(notes) == len(rows)
    assert notes[0].startswith("1. **TRPO (sb3-contrib)**: rl-baselines3-zoo's benchmark")
    assert notes[0].endswith("Source: DLR-RM/rl-baselines3-zoo, benchmark.md (commit 0088472).")
    assert "$10^{6}$" in notes[2]  # a power of ten is set as math
    assert notes[-1] == ("6. **this book: GAIL**: five seeds. "
                         "Source: {numref}`tab-hopper-table`.")


def test_not_numbers_names_each_row_with_words_in_a_numeric_cell() -> None:
    rows = [*published.HOPPER,
            anchors.book_row("GAIL", "Hopper-v5", 1, 1e6, 3500.04, None, "five seeds",
                             "tab-hopper-table")]
    table = anchors.anchors_markdown(rows)
    assert anchors.not_numbers(table) == []
    # a return written in words, or a number with a unit, is caught; a blank is not
    worded = table.replace("| 3,500.0 |", "| about 3,500 |").replace("| 1.00 |", "| 1 M |", 1)
    wrong = anchors.not_numbers(worded)
    assert len(wrong) == 2 and wrong[-1].startswith("this book: GAIL")
