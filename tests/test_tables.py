"""One table writer: pipes in cells never split a row, columns aligned by content."""

import re

import markdown

from piezo_smc.compare.report.tables import escape, md_table


def test_pipes_in_cells_stay_in_their_cell():
    html = markdown.markdown(md_table(["case", "peak |U| [V]"], [["|phi4| >= 9.08", "1.5"]]),
                             extensions=["tables"])
    assert len(re.findall(r"<th[ >]", html)) == 2 and len(re.findall(r"<td[ >]", html)) == 2
    assert "|phi4| &gt;= 9.08" in html and "|" not in html.replace("|phi4|", "").replace("|U|", "")


def test_alignment_text_left_numbers_right():
    text = md_table(["name", "pp"], [["fig8", "50.0 nm"], ["fig9", "-"]])
    assert text.splitlines()[1] == "|:---|---:|"


def test_escape_is_idempotent_and_flattens_lines():
    assert escape(escape("a|b")) == "a\\|b"
    assert escape("a\nb") == "a b"
