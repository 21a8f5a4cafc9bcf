"""generator/datasheet.py: which sequences the contact sheet shows and its grid (the sheet itself is drawn
from a generated dataset in tests/test_generate.py)."""

from __future__ import annotations

from generator.datasheet import SHEET_MAX, _sheet_caption, sheet_columns, sheet_sequences


def _metas(n: int) -> list[dict]:
    families, cameras = ("plaza", "street", "park"), ("arc", "pan", "orbit", "static")
    return [{"name": f"seq_{i:05d}", "scene_family": families[i % 3], "camera": {"heuristic": cameras[i % 4]}}
            for i in range(n)]


def test_the_grid_fits_the_number_of_sequences():
    assert [sheet_columns(n) for n in (1, 2, 3, 4, 7, 12, 24, 25, 36)] == [1, 2, 3, 2, 4, 4, 6, 5, 6]
    for n in range(1, 60):  # never more than a row's worth of empty cells, and as square as that allows
        c = sheet_columns(n)
        rows = -(-n // c)
        assert rows * c - n < c and c >= rows - 2, n


def test_every_sequence_is_shown_up_to_the_cap_and_the_datasheet_says_which():
    metas = _metas(25)
    assert sheet_sequences(metas) == metas  # the default benchmark's 25: all of them (24 were shown before)
    assert _sheet_caption(metas).startswith("all 25 sequences")
    many = _metas(SHEET_MAX + 10)
    shown = sheet_sequences(many)
    assert len(shown) == SHEET_MAX and len({m["name"] for m in shown}) == SHEET_MAX
    assert _sheet_caption(many).startswith(f"{SHEET_MAX} of the {SHEET_MAX + 10} sequences")
    assert {m["scene_family"] for m in shown[:3]} == {"plaza", "street", "park"}  # varied first
