"""Spectra, peaks and the campaign summary, checked on signals with known answers."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shimmylab import InputError
from shimmylab.testbench.files import Channel, read_manifest, write_uff
from shimmylab.testbench.spectra import (
    DEFAULT_HIGHPASS_HZ,
    Spectrum,
    amplitude_spectrum,
    campaign_summary,
    find_peaks,
    noise_floor,
    psd,
)


def tone(amplitude=1e-3, freq=12.34, fs=1000.0, seconds=10.0, quantity="displacement",
         phase=0.3):
    t = np.arange(int(fs * seconds)) / fs
    return Channel("strut_y", quantity, 1 / fs, amplitude * np.sin(2 * np.pi * freq * t + phase))


@pytest.mark.parametrize("window", ["hann", "rect", "flattop"])
@pytest.mark.parametrize("freq", [12.34, 20.0, 91.07])
def test_peak_amplitude_and_frequency_of_a_tone(window, freq):
    spec = amplitude_spectrum(tone(freq=freq), window=window)
    (peak,) = find_peaks(spec, count=1)
    assert peak.frequency_hz == pytest.approx(freq, abs=0.002 * spec.resolution_hz + 1e-9
                                              if window != "flattop" else 0.05)
    assert peak.amplitude == pytest.approx(1e-3, rel=2e-3 if window != "flattop" else 1e-2)


def test_quantity_conversion_in_the_frequency_domain():
    """A displacement tone A has velocity amplitude 2 pi f A and acceleration (2 pi f)^2 A."""
    f, a = 20.0, 1e-4
    ch = tone(amplitude=a, freq=f)
    for quantity, factor in (("velocity", 2 * np.pi * f), ("acceleration", (2 * np.pi * f) ** 2)):
        (peak,) = find_peaks(amplitude_spectrum(ch, quantity=quantity), count=1)
        assert peak.amplitude == pytest.approx(a * factor, rel=1e-4)
    # and back: an acceleration channel integrated twice
    acc = Channel("a", "acceleration", ch.dt, -(2 * np.pi * f) ** 2 * ch.data)
    (peak,) = find_peaks(amplitude_spectrum(acc, quantity="displacement"), count=1)
    assert peak.amplitude == pytest.approx(a, rel=1e-4)


def test_psd_parseval():
    rng = np.random.default_rng(3)
    ch = Channel("n", "velocity", 1e-3, rng.normal(0, 0.02, 200000))
    p = psd(ch)
    assert np.trapezoid(p.density, p.frequency) == pytest.approx(np.var(ch.data), rel=0.02)
    assert p.unit == "(m/s)^2/Hz" and p.to_pandas().size == p.frequency.size


def test_averaging_reduces_noise():
    rng = np.random.default_rng(4)
    ch = tone()
    ch.data = ch.data + rng.normal(0, 1e-3, ch.data.size)
    one = amplitude_spectrum(ch)
    avg = amplitude_spectrum(ch, segments=8)
    band = lambda s: s.amplitude[(s.frequency > 200) & (s.frequency < 400)]  # noqa: E731

    def cv(x):  # scatter of the noise floor relative to its level
        return np.std(x) / np.mean(x)

    assert cv(band(avg)) < 0.6 * cv(band(one))
    assert find_peaks(avg, count=1)[0].frequency_hz == pytest.approx(12.34, abs=0.05)


def test_offset_and_drift_are_removed_before_the_transform():
    """A long accelerometer record: 0.5 m/s^2 offset, drift, a 5 Hz tone of 0.02 m/s^2."""
    fs, seconds, f, a = 200.0, 600.0, 5.0, 0.02
    t = np.arange(int(fs * seconds)) / fs
    rng = np.random.default_rng(1)
    drift = 0.5 + 1e-3 * t + np.cumsum(rng.normal(0, 2e-4, t.size))  # offset, trend, random walk
    ch = Channel("acc", "acceleration", 1 / fs, drift + a * np.sin(2 * np.pi * f * t))
    (peak,) = find_peaks(amplitude_spectrum(ch), count=1)
    assert peak.frequency_hz == pytest.approx(f, abs=1e-3) and peak.bin > 0
    assert peak.amplitude == pytest.approx(a, rel=0.01)
    # integrated twice: the high-pass keeps the drift out; the tone's displacement a/(2 pi f)^2
    s = amplitude_spectrum(ch, quantity="displacement")
    assert s.highpass_hz == DEFAULT_HIGHPASS_HZ and np.all(s.amplitude[s.frequency < 0.5] == 0)
    (peak,) = find_peaks(s, count=1)
    assert peak.frequency_hz == pytest.approx(f, abs=1e-3)
    assert peak.amplitude == pytest.approx(a / (2 * np.pi * f) ** 2, rel=0.01)
    # the mean alone (detrend="mean") still removes the offset
    (peak,) = find_peaks(amplitude_spectrum(ch, detrend="mean"), count=1)
    assert peak.frequency_hz == pytest.approx(f, abs=1e-3)


def test_dc_and_band_edges_are_never_peaks():
    f = np.arange(11.0)
    amp = np.array([9.0, 5.0, 4.0, 6.0, 3.0, 2.0, 1.0, 1.5, 1.2, 7.0, 8.0])
    spec = Spectrum(f, amp, "velocity", "rect", 1.0)
    peaks = find_peaks(spec, count=5, prominence=0.0)
    assert [p.bin for p in peaks] == [3, 7]  # not 0 (DC), not 10 (the spectrum rises to its edge)
    assert [p.bin for p in find_peaks(spec, fmin=4.0, fmax=8.0, prominence=0.0)] == [7]
    assert find_peaks(spec, fmax=math.inf, prominence=0.0).fmax_hz == 10.0
    # largest first by the refined amplitude: two tones between bins, the weaker bin-centred
    t = np.arange(4000) / 1000.0
    x = 1.0 * np.sin(2 * np.pi * 100.125 * t) + 0.9 * np.sin(2 * np.pi * 200.0 * t)
    s = amplitude_spectrum(Channel("x", "velocity", 1e-3, x))
    first, second = find_peaks(s, count=2)
    assert s.amplitude[first.bin] < s.amplitude[second.bin]  # the bins alone rank them wrong
    assert (first.amplitude, second.amplitude) == (pytest.approx(1.0, rel=2e-3),
                                                   pytest.approx(0.9, rel=2e-3))
    flat = amplitude_spectrum(Channel("c", "velocity", 1e-3, np.full(1000, 3.0)))
    assert len(find_peaks(flat)) == 0  # a constant record has no peak at all


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(fmax=0.0), "fmax: must be positive"),
    (dict(fmax=-5.0), "fmax: must be positive"),
    (dict(fmax=float("nan")), "fmax: must be a finite number"),
    (dict(fmin=float("inf")), "fmin: must be a finite number"),
    (dict(fmin=-1.0), "fmin: must be at least 0"),
    (dict(fmin=50.0, fmax=10.0), "fmax: must be above fmin"),
    (dict(count=0), "count: must be at least 1"),
    (dict(prominence=2.0), "prominence: a fraction"),
])
def test_find_peaks_refuses_bad_bands(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        find_peaks(amplitude_spectrum(tone()), **kwargs)


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(segments=0), "segments: must be at least 1"),
    (dict(segments=5000), "segments 5000: too few samples"),
    (dict(overlap=1.0), "overlap: must be below 1"),
    (dict(highpass_hz=-1.0), "highpass_hz: must be at least 0"),
    (dict(highpass_hz=float("nan")), "highpass_hz: must be a finite"),
    (dict(window="kaiser"), "window kaiser: use hann, rect or flattop"),
    (dict(quantity="jerk"), "quantity jerk"),
    (dict(detrend="none"), "detrend none"),
])
def test_amplitude_spectrum_refuses_bad_options(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        amplitude_spectrum(tone(), **kwargs)


def test_typed_results():
    s = amplitude_spectrum(tone(), quantity="velocity")
    assert s.highpass_hz is None and s.measured == "displacement" and s.detrend == "linear"
    assert s.to_pandas().index.name == "frequency_hz"
    assert s.to_xarray().attrs["units"] == "m/s"
    assert len(s.to_dict()["amplitude"]) == s.frequency.size
    peaks = find_peaks(s, count=2)
    df = peaks.to_pandas()
    assert list(df.columns) == ["frequency_hz", "amplitude_m_s", "prominence_m_s", "bin",
                                "noise_floor_m_s"]
    assert df["amplitude_m_s"].iloc[0] == peaks[0].amplitude
    assert peaks.to_dict()["peaks"][0]["frequency_hz"] == peaks[0].frequency_hz


def test_campaign_summary(campaign):
    runs = read_manifest(str(campaign))
    s = campaign_summary(runs, fmax=100.0)
    assert [r.speed_m_s for r in s.rows] == [10.0, 30.0]
    first, last = s.rows
    assert first.velocity_ratio == 1.0
    assert last.velocity_ratio == pytest.approx(last.velocity_amplitude_m_s
                                                / first.velocity_amplitude_m_s)
    # the same number by the independent route: the spectrum's peak in the band
    ch = runs[1].load()
    (pk,) = find_peaks(amplitude_spectrum(ch, quantity="acceleration"), count=1, fmax=100.0)
    assert last.acceleration_amplitude_m_s2 == pk.amplitude
    assert last.acceleration_frequency_hz == pk.frequency_hz
    text = s.to_markdown()
    assert f"| 30 | {last.displacement_amplitude_m:.4g} |" in text and "Band 0 Hz to 100 Hz" in text
    df = s.to_pandas()
    assert list(df.columns)[:4] == ["speed_m_s", "file", "channel", "displacement_amplitude_m"]
    with pytest.raises(InputError, match="fmax: must be positive"):
        campaign_summary(runs, fmax=-1.0)


def noisy_velocity(tone_m_s=0.0, freq=4.8, noise=1e-5, seed=0, fs=2000.0, seconds=4.0):
    """A vibrometer velocity record: white noise (std ``noise`` m/s) and a tone."""
    t = np.arange(int(fs * seconds)) / fs
    x = tone_m_s * np.sin(2 * np.pi * freq * t + 0.4)
    return Channel("strut_y", "velocity", 1 / fs,
                   x + np.random.default_rng(seed).normal(0, noise, t.size))


def test_noise_floor_and_peaks_below_noise():
    """White velocity noise rises as f in the acceleration spectrum: its largest bin near the
    Nyquist frequency outgrows a forced tone at 4.8 Hz but stands only a few times above the
    noise floor; the tone stands far above it."""
    a = 4e-5                                      # m/s: the 5 m/s run of the tester's campaign
    ch = noisy_velocity(a)
    s = amplitude_spectrum(ch, quantity="acceleration")
    (raw,) = find_peaks(s, count=1)
    assert raw.frequency_hz > 500                  # the largest peak is noise
    kept = find_peaks(s, count=1, min_snr=10)
    (pk,) = kept
    assert pk.frequency_hz == pytest.approx(4.8, abs=0.03)  # an eighth of a bin, in noise
    assert pk.amplitude == pytest.approx(2 * np.pi * 4.8 * a, rel=0.03)
    assert pk.snr > 100 and raw.snr < 10
    assert kept.below_noise[0] == raw
    # the floor: white noise of std sigma gives each bin of the single-segment Hann spectrum
    # 2 |X| / sum(w) a Rayleigh amplitude of scale (2 / sum w) sigma sqrt(sum(w^2) / 2)
    # = sigma sqrt(3 / n) (sum w = n/2, sum w^2 = 3n/8), whose lower quartile is
    # scale sqrt(2 ln(4/3)) - checked on the velocity spectrum of noise alone
    quiet = amplitude_spectrum(noisy_velocity(0.0, seed=1))
    n = ch.data.size
    expected = 1e-5 * np.sqrt(3 / n) * np.sqrt(2 * np.log(4 / 3))
    fl = noise_floor(quiet)
    assert np.isnan(fl[0]) and np.nanmedian(fl) == pytest.approx(expected, rel=0.05)
    # converted spectra: the floor follows the f^k of the conversion
    acc = noise_floor(amplitude_spectrum(noisy_velocity(0.0, seed=1), quantity="acceleration"))
    mid = slice(1000, 3000)
    ratio = acc[mid] / fl[mid] / (2 * np.pi * quiet.frequency[mid])
    assert np.allclose(ratio, 1.0, rtol=1e-9)
    assert find_peaks(quiet, count=5, min_snr=10).peaks == ()
    assert len(find_peaks(quiet, count=5, min_snr=10).below_noise) == 5


def noise_campaign(folder, records):
    """A manifest of taxi runs, one UFF file per (speed, channel)."""
    text = ""
    for v, ch in records:
        write_uff(str(folder / f"r{v:g}.uff"), [ch])
        text += f'[[run]]\nfile = "r{v:g}.uff"\nchannel = "strut_y"\nspeed_m_s = {v}\n'
    (folder / "c.toml").write_text(text)
    return read_manifest(str(folder / "c.toml"))


def test_summary_uses_no_noise_peak_as_reference(tmp_path):
    """The lowest speed's acceleration spectrum holds only noise above its tone, and a run
    holds noise alone: noise is never the 1.0 reference, nor a ratio."""
    runs = noise_campaign(tmp_path, [(5.0, noisy_velocity(0.0, seed=2)),
                                     (10.0, noisy_velocity(4e-5, freq=9.6, seed=3)),
                                     (20.0, noisy_velocity(2e-4, freq=19.2, seed=4))])
    s = campaign_summary(runs)
    quiet, mid, top = s.rows
    for q in ("displacement", "velocity", "acceleration"):
        assert math.isnan(quiet.amplitude(q)) and math.isnan(getattr(quiet, f"{q}_ratio"))
        assert getattr(mid, f"{q}_ratio") == 1.0
    assert s.reference_speeds_m_s == (10.0, 10.0, 10.0)
    assert mid.acceleration_frequency_hz == pytest.approx(9.6, abs=0.03)
    assert top.acceleration_ratio == pytest.approx(
        (2e-4 * 19.2 ** 1) / (4e-5 * 9.6), rel=0.03)      # (2 pi f A) over (2 pi f A)
    assert top.acceleration_ratio == top.acceleration_amplitude_m_s2 / \
        mid.acceleration_amplitude_m_s2
    assert mid.acceleration_snr > 10
    text = s.to_markdown()
    assert "| 5 | below noise | - | below noise | - | below noise | - | - / - / - |" in text
    assert "(d: 10 m/s, v: 10 m/s, a: 10 m/s)" in text
    assert "- 5 m/s, acceleration: " in text and "- 10 m/s, acceleration: " in text
    assert f"| {mid.acceleration_amplitude_m_s2:.4g} * |" in text
    # min_snr 0: the largest peak whatever the noise (the behaviour the tester flagged)
    raw = campaign_summary(runs, min_snr=0)
    assert raw.rows[1].acceleration_frequency_hz > 500 and raw.below_noise == ()
    with pytest.raises(InputError, match="min_snr: must be at least 0"):
        campaign_summary(runs, min_snr=-1)


def test_testbench_does_not_import_plots():
    """The library layer returns data; figures live in shimmylab.plots (a higher layer)."""
    code = ("import sys, shimmylab.testbench.spectra, shimmylab.testbench.correlation, "
            "shimmylab.testbench.rig; "
            "assert not [m for m in sys.modules if m.startswith('shimmylab.plots')]")
    subprocess.run([sys.executable, "-c", code], check=True)
    src = Path(__file__).resolve().parents[2] / "src" / "shimmylab" / "testbench"
    for path in src.glob("*.py"):
        assert "shimmylab.plots" not in path.read_text() and "matplotlib" not in path.read_text()


@pytest.mark.parametrize("window", ["hann", "rect", "flattop"])
@pytest.mark.parametrize("quantity", ["velocity", "acceleration"])
def test_a_converted_spectrum_refines_its_peak_as_the_measured_one(window, quantity):
    """A displacement tone exactly on a bin, as acceleration with the flat top, read
    50.145 Hz (the refinement ran on the (2 pi f)^2-tilted bins); closed form: frequency f,
    amplitude (2 pi f)^k A."""
    f, a = 50.0, 1e-4
    spec = amplitude_spectrum(tone(amplitude=a, freq=f), window=window, quantity=quantity)
    (peak,) = find_peaks(spec, count=1)
    base = find_peaks(amplitude_spectrum(tone(amplitude=a, freq=f), window=window), count=1)
    k = {"velocity": 1, "acceleration": 2}[quantity]
    assert peak.frequency_hz == pytest.approx(base.peaks[0].frequency_hz, abs=1e-9)
    assert peak.frequency_hz == pytest.approx(f, abs=1e-6 if window != "flattop" else 1e-3)
    assert peak.amplitude == pytest.approx((2 * np.pi * f) ** k * a,
                                           rel=2e-3 if window != "flattop" else 1e-2)
