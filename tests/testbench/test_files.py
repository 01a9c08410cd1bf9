"""Test-data readers: formats, units, truncation, sources, checked on files with known content."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import pyuff
from promptly import returns_promptly

from shimmylab import InputError
from shimmylab.cli import run
from shimmylab.testbench.files import (
    Channel,
    parse_unit,
    read_channels,
    read_manifest,
    write_csv,
    write_uff,
)

G = 9.80665  # standard gravity, written out independently of the library


def tone(amplitude=1e-3, freq=12.34, fs=1000.0, seconds=10.0, quantity="displacement",
         phase=0.3):
    t = np.arange(int(fs * seconds)) / fs
    return Channel("strut_y", quantity, 1 / fs, amplitude * np.sin(2 * np.pi * freq * t + phase))


def uff_file(path, records, units=None):
    """A UFF file written by pyuff itself: optional dataset 164, then datasets 58."""
    uff = pyuff.UFF(str(path))
    if units is not None:
        uff.write_sets(pyuff.prepare_164(**units), mode="add")
    for rec in records:
        fields = dict(binary=1, id1="strut_y", func_type=1, rsp_node=1, rsp_dir=2, ref_node=0,
                      ref_dir=0, abscissa_spacing=1, abscissa_spec_data_type=17,
                      ordinate_spec_data_type=11, ordinate_axis_units_lab="NONE",
                      abscissa_axis_units_lab="s", orddenom_spec_data_type=0,
                      z_axis_spec_data_type=0, data=np.sin(np.arange(64) / 3.0),
                      x=np.arange(64) * 1e-3)
        fields.update(rec)
        uff.write_sets(pyuff.prepare_58(**fields), mode="add")
    return str(path)


@pytest.mark.parametrize("suffix", [".uff", ".csv"])
def test_write_and_read_back(tmp_path, suffix):
    chans = [tone(quantity="velocity"), tone(amplitude=2.0, quantity="acceleration")]
    chans[1].name = "hub_a"
    path = str(tmp_path / f"run{suffix}")
    (write_uff if suffix == ".uff" else write_csv)(path, chans)
    back = read_channels(path)
    assert back.names == ["strut_y", "hub_a"]
    assert [c.quantity for c in back] == ["velocity", "acceleration"]
    for a, b in zip(chans, back, strict=True):
        assert b.dt == pytest.approx(a.dt, rel=1e-12)
        assert np.allclose(b.data, a.data, rtol=1e-6, atol=1e-12)
        assert b.scale_to_si == 1.0
    assert back.to_pandas().shape == (chans[0].data.size, 2)
    ds = back.to_xarray()
    assert ds["hub_a"].attrs["units"] == "m/s^2" and ds["strut_y"].sizes["t"] == 10000
    d = back.to_dict(data=False)
    assert d["channels"][1]["quantity"] == "acceleration" and "data" not in d["channels"][1]


def test_uff_quantity_from_data_type_not_label(tmp_path):
    """The record name says 'Geschwindigkeit' style text; the ordinate type decides."""
    ch = tone(quantity="acceleration")
    ch.name = "Beschleunigung / Geschwindigkeit"
    path = str(tmp_path / "x.uff")
    write_uff(path, [ch])
    (back,) = read_channels(path)
    assert back.quantity == "acceleration" and back.quantity_source == "ordinate data type"


# ----------------------------------------------------------------- units
@pytest.mark.parametrize("label, code, quantity, factor", [
    ("g", 12, "acceleration", G),
    ("mm/s", 11, "velocity", 1e-3),
    ("um", 8, "displacement", 1e-6),
    ("m/s^2", 1, "acceleration", 1.0),     # general type: the label gives the quantity
    ("mm/s2", 0, "acceleration", 1e-3),
    ("in/s", 11, "velocity", 0.0254),
])
def test_uff_units_are_read_and_converted(tmp_path, label, code, quantity, factor):
    raw = np.sin(np.arange(64) / 3.0)
    path = uff_file(tmp_path / "u.uff", [dict(ordinate_axis_units_lab=label,
                                              ordinate_spec_data_type=code, data=raw)])
    (ch,) = read_channels(path)
    assert ch.quantity == quantity and ch.declared_unit == label
    assert ch.quantity_source == ("ordinate data type" if code in (8, 11, 12) else "unit label")
    assert np.allclose(ch.data, raw * factor, rtol=1e-12)


def test_uff_units_dataset_164_and_exponents(tmp_path):
    """No unit label: the record's length exponent and the 164 length factor (mm) decide."""
    mm = dict(units_code=5, units_description="mm (milli newton)", temp_mode=1, length=1000.0,
              force=1000.0, temp=1.0, temp_offset=273.15)
    raw = np.cos(np.arange(64) / 5.0)
    path = uff_file(tmp_path / "mm.uff", [dict(data=raw, ordinate_spec_data_type=11)], units=mm)
    (ch,) = read_channels(path)
    assert ch.quantity == "velocity" and np.allclose(ch.data, raw / 1000.0, rtol=1e-12)
    assert "mm (milli newton)" in ch.declared_unit
    # a general record with length exponent 1 and an assumed quantity: also in mm
    path = uff_file(tmp_path / "gen.uff", [dict(data=raw, ordinate_spec_data_type=1,
                                                ordinate_len_unit_exp=1)], units=mm)
    (ch,) = read_channels(path, assume_quantity="displacement")
    assert ch.quantity_source == "assumed" and np.allclose(ch.data, raw / 1000.0, rtol=1e-12)
    # without a 164 the file is SI
    path = uff_file(tmp_path / "si.uff", [dict(data=raw, ordinate_spec_data_type=12)])
    (ch,) = read_channels(path)
    assert np.array_equal(ch.data, raw)


def test_uff_label_in_latin1(tmp_path):
    """m/s\\xb2 written by an older export in Latin-1 is read as m/s^2."""
    path = uff_file(tmp_path / "l.uff", [dict(ordinate_axis_units_lab="m/s2",
                                              ordinate_spec_data_type=1)])
    data = open(path, "rb").read()
    open(path, "wb").write(data.replace(b"m/s2 ", b"m/s\xb2 ", 1))
    (ch,) = read_channels(path)
    assert ch.quantity == "acceleration" and ch.quantity_source == "unit label"


def test_uff_unit_refusals(tmp_path, capsys):
    def refused(fragment, **rec):
        path = uff_file(tmp_path / "r.uff", [rec])
        with pytest.raises(InputError, match=fragment) as info:
            read_channels(path)
        assert "r.uff" in str(info.value) and "record 1 ('strut_y')" in str(info.value)
        os.unlink(path)

    refused("unit 'V' cannot be interpreted", ordinate_axis_units_lab="V")
    refused("unit 'm/s' \\(velocity\\) contradicts its data type 12", ordinate_axis_units_lab="m/s",
            ordinate_spec_data_type=12)
    refused("exponents \\(length 1, force 1", ordinate_spec_data_type=1, ordinate_len_unit_exp=1,
            ordinate_force_unit_exp=1)
    refused("abscissa unit 'Hz' is not a time", abscissa_axis_units_lab="Hz")
    refused("function type 4 is not a time response", func_type=4)
    refused("general\\) and no unit label: .*give it with assume_quantity",
            ordinate_spec_data_type=1)
    # the command line names its flag, and --quantity supplies the quantity (and says so)
    path = uff_file(tmp_path / "q.uff", [dict(ordinate_spec_data_type=0)])
    assert run(["test", "spectra", path]) == 2
    assert "give it with --quantity" in capsys.readouterr().err
    assert run(["test", "spectra", path, "--quantity", "velocity", "--json"]) == 0
    (ch,) = json.loads(capsys.readouterr().out)["channels"]
    assert ch["measured"] == "velocity" and ch["quantity_source"] == "assumed"
    path = uff_file(tmp_path / "a.uff", [dict(ordinate_spec_data_type=1,
                                              ordinate_axis_units_lab="m/s^2")])
    assert run(["test", "spectra", path, "--quantity", "acceleration", "--json"]) == 0
    (ch,) = json.loads(capsys.readouterr().out)["channels"]
    assert ch["measured"] == "acceleration" and ch["quantity_source"] == "unit label"


def test_parse_unit():
    assert (parse_unit("m s^-2").quantity, parse_unit("m s^-2").factor) == ("acceleration", 1.0)
    assert parse_unit("\u00b5m/s").to_dict() == {"label": "\u00b5m/s", "quantity": "velocity",
                                                "factor": 1e-6}
    assert (parse_unit("MM/S").quantity, parse_unit("MM/S").factor) == ("velocity", 1e-3)
    assert parse_unit("mils") is None and parse_unit("ms") is None and parse_unit("N") is None


def test_csv_units_and_byte_order_mark(tmp_path):
    rows = "".join(f"{i * 0.001},{np.sin(i)},{np.cos(i)}\n" for i in range(20))
    path = tmp_path / "b.csv"
    path.write_text("\ufefft [s],v [mm/s],a [g]\n" + rows, encoding="utf-8")
    v, a = read_channels(str(path))
    assert (v.name, v.quantity, a.quantity) == ("v", "velocity", "acceleration")
    assert np.allclose(v.data, 1e-3 * np.sin(np.arange(20)), rtol=1e-12)
    assert np.allclose(a.data, G * np.cos(np.arange(20)), rtol=1e-12)


# ----------------------------------------------------------------- truncation
def _records(raw: bytes) -> list[tuple[int, int]]:
    """(start, end) byte offsets of each record, end at its closing '    -1'."""
    tags = [i for i in range(len(raw)) if raw.startswith(b"    -1\n", i)]
    return list(zip(tags[::2], tags[1::2], strict=True))


def _header_end(raw: bytes, start: int) -> int:
    i = start
    for _ in range(13):
        i = raw.index(b"\n", i) + 1
    return i


@pytest.mark.parametrize("binary", [True, False])
def test_uff_record_cut_to_half_its_data_is_refused(tmp_path, binary):
    a, b = tone(seconds=4.0), tone(seconds=4.0, quantity="velocity")
    b.name = "hub_v"
    path = tmp_path / "h.uff"
    write_uff(str(path), [a, b], binary=binary)
    raw = path.read_bytes()
    (_, _), (s2, e2) = _records(raw)
    h = _header_end(raw, s2)
    if binary:
        cut = raw[:h] + raw[h:h + (e2 - h) // 2] + raw[e2:]     # half the data, trailer kept
    else:
        lines = raw[h:e2].splitlines(True)
        cut = raw[:h] + b"".join(lines[: len(lines) // 2]) + raw[e2:]
    path.write_bytes(cut)
    with pytest.raises(InputError) as info:
        read_channels(str(path))
    assert str(info.value) == (f"file {path}: record 2 ('hub_v'): declares 4000 points, holds "
                               "2000 (truncated)")


def test_uff_second_record_cut_short_is_refused(tmp_path):
    a, b = tone(seconds=2.0), tone(seconds=2.0)
    b.name = "hub_v"
    path = tmp_path / "s.uff"
    write_uff(str(path), [a, b])
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) - 3000])   # the file ends inside record 2
    with pytest.raises(InputError, match=r"record 2 \('hub_v'\): truncated: the file ends "
                                         r"inside it") as info:
        read_channels(str(path))
    assert "s.uff" in str(info.value)


# ----------------------------------------------------------------- sources
def _returns_promptly(fn):
    return returns_promptly(fn, 10, "blocked on the source")


@pytest.mark.parametrize("name", ["f.csv", "f.uff", "f.toml"])
def test_fifo_and_folder_are_refused(tmp_path, name):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    read = read_manifest if name.endswith(".toml") else read_channels
    err = _returns_promptly(lambda: read(str(fifo)))
    assert isinstance(err, InputError) and "not a regular file" in str(err)
    folder = tmp_path / f"d{name}"
    folder.mkdir()
    err = _returns_promptly(lambda: read(str(folder)))
    assert isinstance(err, InputError) and "is a folder" in str(err)


def test_manifest(tmp_path):
    write_csv(str(tmp_path / "a.csv"), [tone()])
    (tmp_path / "c.toml").write_text(
        '\ufeff[[run]]\nfile = "a.csv"\nchannel = "strut_y"\nspeed_m_s = 10\n'
        '[[run]]\nfile = "a.csv"\nchannel = "strut_y"\nspeed_m_s = 5.0\nnotes = "slow"\n',
        encoding="utf-8")
    runs = read_manifest(str(tmp_path / "c.toml"))
    assert [r.speed_m_s for r in runs] == [5.0, 10.0] and runs[0].notes == "slow"
    assert runs[0].load().quantity == "displacement"
    assert list(runs.to_pandas()["speed_m_s"]) == [5.0, 10.0]
    os.mkfifo(tmp_path / "p.csv")
    (tmp_path / "p.toml").write_text('[[run]]\nfile = "p.csv"\nchannel = "a"\nspeed_m_s = 5\n')
    err = _returns_promptly(lambda: read_manifest(str(tmp_path / "p.toml")))
    assert isinstance(err, InputError) and "not a readable regular file" in str(err)


def test_bad_files(tmp_path):
    def bad(name, text, fragment):
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(InputError, match=fragment) as info:
            read_channels(str(path)) if not name.endswith(".toml") else read_manifest(str(path))
        assert name in str(info.value) and "\n" not in str(info.value)

    rows = "".join(f"{i * 0.001},{np.sin(i)}\n" for i in range(20))
    bad("h.csv", "time,v\n" + rows, "NAME \\[UNIT\\]")
    bad("u.csv", "t [s],v [km/h]\n" + rows, "unit 'km/h'")
    bad("m.csv", "t [s],v [m/s],w [m]\n" + rows, "line 2: 2 columns")
    bad("n.csv", "t [s],v [m/s]\n" + rows.replace(f"{np.sin(5)}", "nan", 1),
        "line 7: sample is not a finite")
    bad("s.csv", "t [s],v [m/s]\n" + rows.replace("0.005,", "0.0052,", 1), "not uniform")
    bad("x.csv", "t [s],v [m/s]\n" + rows.replace(f"{np.sin(3)}", "abc", 1), "line 5")
    bad("d.csv", "t [s],v [m/s],v [m]\n" + rows, "channel 'v' appears 2 times")
    bad("c.toml", '[[run]]\nfile = "missing.uff"\nchannel = "a"\nspeed_m_s = 5\n',
        "does not exist")
    bad("d.toml", '[[run]]\nfile = "x"\n', "missing 'channel'")
    # a truncated binary UFF
    write_uff(str(tmp_path / "t.uff"), [tone()])
    data = (tmp_path / "t.uff").read_bytes()
    (tmp_path / "t.uff").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="t.uff: record 1 \\('strut_y'\\): truncated"):
        read_channels(str(tmp_path / "t.uff"))
    (tmp_path / "g.uff").write_text("garbage\n")
    with pytest.raises(InputError, match="g.uff"):
        read_channels(str(tmp_path / "g.uff"))
