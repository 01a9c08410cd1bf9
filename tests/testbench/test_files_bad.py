"""Bad test data refused where it is read: truncated CSV lines, samples out of range,
manifest typos and repeated taxi speeds, and records that would hang the mode fit."""

from __future__ import annotations

import numpy as np
import pytest
from promptly import returns_promptly

from shimmylab import InputError
from shimmylab.cli import run
from shimmylab.testbench.correlation import identify_modes
from shimmylab.testbench.files import (
    MAX_SAMPLE,
    Channel,
    read_channels,
    read_manifest,
    write_csv,
    write_uff,
)
from shimmylab.testbench.spectra import amplitude_spectrum, find_peaks, psd


def tone(amplitude=1e-3, freq=12.34, fs=1000.0, seconds=2.0, quantity="velocity"):
    t = np.arange(int(fs * seconds)) / fs
    return Channel("strut_y", quantity, 1 / fs, amplitude * np.sin(2 * np.pi * freq * t + 0.3))


def decay(n=2000, fs=1000.0, freq=12.0, zeta=0.02, noise=0.0):
    t = np.arange(n) / fs
    w = 2 * np.pi * freq
    x = 2.4e-5 * np.exp(-zeta * w * t) * np.cos(w * np.sqrt(1 - zeta**2) * t)
    return Channel("strut_y", "velocity", 1 / fs,
                   x + noise * np.random.default_rng(0).standard_normal(n), source="decay")




# ----------------------------------------------------------------- truncated CSV
@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_csv_cut_inside_the_last_number_is_refused(tmp_path, newline):
    ch = tone()
    path = tmp_path / "c.csv"
    write_csv(str(path), [ch])
    raw = path.read_bytes().replace(b"\r\n", newline.encode())
    body = raw.rstrip(b"\r\n")
    comma = body.rindex(b",")
    cut = body[: comma + 5]                 # the last number cut to 4 characters
    assert len(body) - comma > 10 and cut.count(b",") == ch.data.size + 1
    path.write_bytes(cut)
    lines = cut.count(newline.encode()) + 1                 # header + samples, counted here
    assert lines == ch.data.size + 1
    with pytest.raises(InputError) as info:
        read_channels(str(path))
    assert str(info.value).startswith(f"file {path}: line {lines}: truncated: the last line "
                                      "has no line end")
    # the same bytes with the line end restored are read (the refusal is the missing end),
    # and without the cut line they are the samples written, one fewer
    path.write_bytes(cut + newline.encode())
    assert read_channels(str(path))[0].data.size == ch.data.size
    path.write_bytes(cut.rsplit(newline.encode(), 1)[0] + newline.encode())
    (back,) = read_channels(str(path))
    np.testing.assert_array_equal(back.data, ch.data[:-1])


def test_cli_refuses_a_truncated_csv_with_one_line(tmp_path, capsys):
    path = tmp_path / "c.csv"
    write_csv(str(path), [tone()])
    path.write_bytes(path.read_bytes()[:20000])
    assert run(["test", "spectra", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith(f"error: file {path}: line ")
    assert "truncated" in err and "Traceback" not in err


# ----------------------------------------------------------------- sample range
@pytest.mark.parametrize("suffix", [".csv", ".uff"])
@pytest.mark.parametrize("value", [1e308, -1e308, 1e101])
def test_samples_beyond_the_bound_are_refused(tmp_path, suffix, value):
    ch = tone()
    ch.data[100] = value
    path = tmp_path / f"h{suffix}"
    (write_csv if suffix == ".csv" else write_uff)(str(path), [ch])
    with pytest.raises(InputError) as info:
        read_channels(str(path))
    msg = str(info.value)
    assert msg.startswith(f"file {path}") and "sample 100 is " in msg and "1e+100 m/s" in msg
    if suffix == ".csv":
        assert "line 102: " in msg          # header on line 1, sample 0 on line 2


def test_samples_beyond_the_bound_after_unit_conversion(tmp_path):
    # 2e99 km/s is within the bound as written but 2e102 m/s in SI
    path = tmp_path / "k.csv"
    rows = "".join(f"{i * 1e-3!r},{2e99 if i == 9 else float(np.sin(i))!r}\n"
                   for i in range(40))
    path.write_text("t [s],v [km/s]\n" + rows)
    with pytest.raises(InputError, match=r"line 11: sample 9 is 2e\+102 m/s"):
        read_channels(str(path))


def test_samples_within_the_bound_give_finite_spectra(tmp_path):
    """The bound's reason: a tone at MAX_SAMPLE read, differentiated twice, has a finite PSD
    and the amplitude spectrum of (2 pi f)^2 * A (computed here)."""
    a, f = 0.99 * MAX_SAMPLE, 50.0       # 50 Hz: 100 whole cycles in 2 s, on a bin
    path = tmp_path / "ok.csv"
    write_csv(str(path), [tone(amplitude=a, freq=f, quantity="displacement")])
    (ch,) = read_channels(str(path))
    p = psd(ch, quantity="acceleration")
    assert np.isfinite(p.density).all() and p.density.max() > 0
    (peak,) = find_peaks(amplitude_spectrum(ch, quantity="acceleration"), count=1, fmin=10.0)
    assert peak.bin == 100 and np.isfinite(peak.noise_floor)          # 50 Hz / 0.5 Hz bins
    assert peak.amplitude == pytest.approx((2 * np.pi * f) ** 2 * a, rel=1e-3)


@pytest.mark.parametrize("value", [1e200, np.inf])
def test_spectra_refuse_a_channel_made_in_code_out_of_range(value):
    ch = tone()
    ch.data[7] = value
    ch.source = "made"
    for fn in (amplitude_spectrum, psd):
        with pytest.raises(InputError, match="made: sample 7 is"):
            fn(ch)


def test_cli_psd_of_huge_samples_exits_2_without_output(tmp_path, capsys):
    ch = tone()
    ch.data[100] = 1e308
    path, out = tmp_path / "h.csv", tmp_path / "p.csv"
    write_csv(str(path), [ch])
    assert run(["test", "spectra", str(path), "--psd", str(out)]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and err.count("\n") == 1 and "sample 100 is 1e+308" in err
    assert not out.exists()


# ----------------------------------------------------------------- the mode fit
def test_a_spike_at_the_end_of_a_decay_is_refused_not_hung():
    """A decay ending on a sample 1000 times its start (a cut CSV line read as 1.0465 instead
    of 1.0465e-06) gives a pole growing per sample; its Vandermonde basis overflowed and
    LAPACK's least squares hung on the inf values."""
    ch = decay(n=618, fs=2000.0, zeta=0.05, noise=1e-8)   # as the rig's run cut short
    ch.data[-1] = 1.0465
    err = returns_promptly(lambda: identify_modes(ch, order=8), 20.0, "identify_modes")
    assert isinstance(err, InputError), err
    assert str(err).startswith("decay: a pole grows") and "not a free decay" in str(err)
    # the clean decay is identified: the pole of 12 Hz, 2 % damping (damped frequency)
    modes = identify_modes(decay(n=618), order=2)
    assert modes[0].frequency_hz == pytest.approx(12.0 * np.sqrt(1 - 0.02**2), rel=1e-6)
    assert modes[0].damping_ratio == pytest.approx(0.02, rel=1e-6)


# ----------------------------------------------------------------- manifests
def _manifest(tmp_path, runs):
    write_csv(str(tmp_path / "a.csv"), [tone()])
    text = "".join("[[run]]\nfile = \"a.csv\"\nchannel = \"strut_y\"\n" +
                   "".join(f"{k} = {v}\n" for k, v in r.items()) for r in runs)
    path = tmp_path / "c.toml"
    path.write_text(text)
    return str(path)


def test_manifest_unknown_key_is_refused_with_the_nearest_key(tmp_path):
    path = _manifest(tmp_path, [{"speed_m_s": 5.0}, {"speed_m_s": 6.0, "speeed": 3}])
    with pytest.raises(InputError) as info:
        read_manifest(path)
    assert str(info.value).startswith(f"file {path}: run 2: unknown key 'speeed' (did you "
                                      "mean 'speed_m_s'?)")


def test_manifest_two_taxi_runs_at_one_speed_are_refused(tmp_path, capsys):
    path = _manifest(tmp_path, [{"speed_m_s": 5.0}, {"speed_m_s": 10}, {"speed_m_s": 5}])
    with pytest.raises(InputError) as info:
        read_manifest(path)
    assert str(info.value).startswith(f"file {path}: runs 1 and 3 are both taxi runs at "
                                      "speed_m_s = 5")
    out = tmp_path / "summary"
    assert run(["test", "summary", path, "--out", str(out)]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and err.count("\n") == 1 and not out.exists()


def test_manifest_impact_runs_may_repeat_a_speed(tmp_path):
    # repeats of impact runs are the damping extrapolation's uncertainty; a taxi run may
    # share a speed with impact runs
    path = _manifest(tmp_path, [{"speed_m_s": 5.0, "test": '"impact"'},
                                {"speed_m_s": 5.0, "test": '"impact"'},
                                {"speed_m_s": 5.0}])
    runs = read_manifest(path)
    assert [r.speed_m_s for r in runs.impact] == [5.0, 5.0] and len(runs.taxi) == 1
