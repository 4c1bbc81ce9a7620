"""The one Markdown table function (paddysim.markdown)."""

import pytest

from paddysim.markdown import md_table


def test_md_table_renders_header_rule_and_rows():
    out = md_table(["a", "b"], [["1", "2"], ["3", "4"]])
    assert out.splitlines() == ["| a | b |", "|---|---|", "| 1 | 2 |", "| 3 | 4 |"]


def test_md_table_refuses_a_ragged_row():
    with pytest.raises(ValueError, match="row 1 has 1 cells"):
        md_table(["a", "b"], [["1", "2"], ["3"]])
