"""docs/testdata.md shows what the rig and test commands print today.

The worked example (`shimmylab rig simulate --out rig`, then `test spectra` and `test
summary`) had drifted from the output (`6.3589 Hz 4.466e-06` in the doc, `6.3662 Hz
4.462e-06` printed): the commands are read from the doc, run, and their output compared
with the blocks and numbers the doc shows. The default campaign takes about 30 s to
simulate; both tests share it (one xdist worker).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from shimmylab.cli import run

DOC = Path(__file__).resolve().parents[2] / "docs" / "testdata.md"

pytestmark = pytest.mark.xdist_group("testdata_md")


def _command(text: str, pattern: str) -> list[str]:
    """The arguments of the first ```shimmylab ...``` in ``text`` matching ``pattern``."""
    found = re.search(r"`(shimmylab " + pattern + r"[^`]*)`", text)
    assert found is not None, pattern
    return shlex.split(found.group(1))[1:]


def _shown(value: float, printed: str) -> bool:
    """``value`` is what ``printed`` says: within half a unit of its last printed digit."""
    mantissa, _, exponent = printed.lower().partition("e")
    unit = 10.0 ** (int(exponent or 0) - len(mantissa.partition(".")[2]))
    return abs(value - float(printed)) <= 0.5 * unit * (1 + 1e-9)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """The doc's campaign, made by the doc's command, in a folder of its own (the cwd)."""
    text = DOC.read_text()
    folder = tmp_path_factory.mktemp("testdata_md")
    args = _command(text, r"rig simulate --out rig")
    import os

    here = os.getcwd()
    os.chdir(folder)
    try:
        assert run([*args, "--quiet"]) == 0
    finally:
        os.chdir(here)
    return text, folder


def _in(folder: Path, argv: list[str], capsys) -> str:
    import os

    capsys.readouterr()
    here = os.getcwd()
    os.chdir(folder)
    try:
        assert run(argv) == 0
    finally:
        os.chdir(here)
    return capsys.readouterr().out


def test_the_spectra_block_is_what_test_spectra_prints(rig, capsys):
    text, folder = rig
    args = _command(text, r"test spectra rig/run-20ms\.uff")
    block = text.split(" ".join(["shimmylab", *args]) + "`", 1)[1]
    shown = block.split("```\n", 1)[1].split("```", 1)[0]
    assert _in(folder, args, capsys) == shown
    assert len(shown.splitlines()) == 1 + int(args[args.index("--peaks") + 1])


def test_the_summary_table_and_its_paragraph_are_what_test_summary_gives(rig, capsys, tmp_path):
    text, folder = rig
    args = _command(text, r"test summary rig/campaign\.toml --out summary")
    after = text.split(" ".join(["shimmylab", *args]) + "`", 1)[1]
    table = [line for line in after.split("\n\n")[1].splitlines() if line.startswith("|")]
    assert len(table) == 2 + 6  # header, rule, the six taxi speeds
    out = _in(folder, [*args, "--quiet"], capsys)
    assert [line for line in out.splitlines() if line.startswith("|")] == table
    # the full band (no --fmax): the noise peak and the harmonic the paragraph names
    from shimmylab.testbench.files import read_manifest
    from shimmylab.testbench.spectra import campaign_summary

    full = campaign_summary(read_manifest(str(folder / "rig" / "campaign.toml")))
    flat = " ".join(text.split())
    num = r"([0-9.]+(?:e-?[0-9]+)?)"
    noise_a, noise_f, noise_snr = re.search(
        r"largest peak is noise, " + num + r" m/s\^2 at " + num + r" Hz, " + num
        + " times the floor", flat).groups()
    row = full.rows[0]
    assert row.speed_m_s == 5.0
    (peak,) = [p for v, q, p in full.below_noise if v == 5.0 and q == "acceleration"]
    assert _shown(peak.amplitude, noise_a) and _shown(peak.frequency_hz, noise_f)
    assert _shown(peak.snr, noise_snr)
    used_a, used_f, used_snr = re.search(
        r"the third run-out harmonic, " + num + r" m/s\^2 at " + num + r" Hz \(" + num
        + " times the floor\\)", flat).groups()
    assert _shown(row.acceleration_amplitude_m_s2, used_a)
    assert _shown(row.acceleration_frequency_hz, used_f)
    assert _shown(row.acceleration_snr, used_snr)
    (rise,) = re.search(r"displacement peak stays near 4\.4 um and rises " + num
                        + " % by 30 m/s", flat).groups()
    last = full.rows[-1]
    assert last.speed_m_s == 30.0
    assert round(100 * (last.displacement_ratio - 1)) == int(rise)
