"""Printed lines carry no trailing spaces: rich drew a markdown table's blank top and bottom
edges as a line of spaces the table's width (`shimmylab critical | cat -A` showed 120)."""

from __future__ import annotations

import pytest

from shimmylab.cli import run


@pytest.mark.parametrize("argv", [["critical"], ["analyze", "--plot", "vgf.png"],
                                  ["eig", "--speed", "100"], ["params", "show"], ["models"]])
def test_no_printed_line_ends_in_a_space(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # analyze writes its figure
    assert run(argv) == 0
    out = capsys.readouterr().out
    assert "| " in out  # a table was printed: what the test is about
    bad = [i for i, line in enumerate(out.split("\n")) if line != line.rstrip()]
    assert bad == [], (argv, [out.split("\n")[i][:20] + "..." for i in bad])
    lines = out.split("\n")
    first = next(i for i, line in enumerate(lines) if line.startswith("| "))
    assert first > 0 and lines[first - 1] == ""  # the blank line before the table: kept, empty
