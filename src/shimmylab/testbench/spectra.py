"""Spectra of test data: amplitude spectra, PSDs, peaks, campaign summaries.

*Amplitude* means the single-sided **peak amplitude of a sinusoid** in SI
units: a signal ``A sin(2 pi f t)`` has amplitude ``A`` at ``f`` (not RMS,
not a raw FFT magnitude).

Conventions, applied by every function here:

* **Detrending**: each segment's linear trend (``detrend="linear"``, the
  default) or its mean (``"mean"``) is removed before the window and the
  transform, so an offset or a slow drift of the sensor does not leak into
  the low bins.
* **Quantity conversion**: spectra of one quantity are obtained from any
  other by integration or differentiation in the frequency domain (division
  or multiplication by ``i 2 pi f``).
* **High-pass of integrated spectra**: an integrated spectrum (velocity or
  displacement from acceleration, displacement from velocity) is set to zero
  below ``highpass_hz`` (default ``max(0.5 Hz, 2 bins)``), so that integration
  does not turn residual drift into the largest "peak". A ``highpass_hz``
  given explicitly applies to any spectrum. The DC bin of a converted
  spectrum is always zero.
* **Peaks** are searched in a band ``[fmin, fmax]``, above the high-pass, and
  never at the DC bin or at the band's edge bins (a peak is a local maximum
  with both neighbours in the band).
* **Noise floor** (:func:`noise_floor`): the running lower quartile of the
  spectrum over 5 % of the band's bins (at least 41), taken on the spectrum
  converted back to the measured quantity (where sensor noise is white) and
  converted again. Each peak carries the floor at its bin; the campaign
  summary uses only peaks standing at least ``NOISE_FACTOR`` (10) times
  above it, and reports a spectrum with none as below noise.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.results import jsonable, unit_frame, unit_suffix
from shimmylab.testbench._checks import OptionError, band, choice, integer, number
from shimmylab.testbench.files import MIN_SAMPLES, QUANTITIES, UNITS, Channel, Run, _check_samples

__all__ = ["Spectrum", "PowerSpectrum", "Peak", "PeakList", "SummaryRow", "CampaignSummary",
           "amplitude_spectrum", "psd", "find_peaks", "noise_floor", "campaign_summary",
           "DEFAULT_HIGHPASS_HZ", "NOISE_FACTOR", "WINDOWS", "DETRENDS"]

DEFAULT_HIGHPASS_HZ = 0.5
WINDOWS = ("hann", "rect", "flattop")
DETRENDS = ("linear", "mean")
NOISE_FACTOR = 10.0     # a summary peak stands at least this factor above the noise floor
_FLOOR_QUANTILE = 25.0  # percent: the running lower quartile
_FLOOR_WIDTH = 0.05     # of the band's bins (at least _FLOOR_MIN_BINS)
_FLOOR_MIN_BINS = 41
_ORDER = {"displacement": 0, "velocity": 1, "acceleration": 2}


@dataclass(frozen=True)
class Spectrum:
    """Single-sided amplitude spectrum of one quantity.

    Attributes
    ----------
    frequency : ndarray
        Bin frequencies [Hz], from 0.
    amplitude : ndarray
        Peak amplitude of a sinusoid at each frequency, SI units of ``quantity``.
    quantity : str
        Displacement, velocity or acceleration.
    window : {"hann", "rect", "flattop"}
    resolution_hz : float
        Bin spacing [Hz].
    measured : str
        Quantity of the channel it was computed from.
    channel : str
        Channel name.
    detrend : {"linear", "mean"}
        What was removed from each segment before the transform.
    highpass_hz : float or None
        Below it the spectrum is zero [Hz]; None when no high-pass applies.
    segments : int
        Segments averaged.
    """

    frequency: np.ndarray
    amplitude: np.ndarray
    quantity: str
    window: str
    resolution_hz: float
    measured: str = ""
    channel: str = ""
    detrend: str = "linear"
    highpass_hz: float | None = None
    segments: int = 1

    @property
    def unit(self) -> str:
        """SI unit of the amplitudes."""
        return UNITS[self.quantity]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the fields (arrays as lists) and ``unit``."""
        d = {k: v for k, v in asdict(self).items() if k not in ("frequency", "amplitude")}
        return jsonable({**d, "unit": self.unit, "frequency_hz": self.frequency.tolist(),
                         "amplitude": self.amplitude.tolist()})

    def to_pandas(self):
        """A :class:`pandas.Series` of amplitudes indexed by ``frequency_hz``, named
        ``<quantity>_amplitude_<unit>`` (``velocity_amplitude_m_s``); ``attrs["units"]``
        maps the name and the index to their units (docs/conventions.md)."""
        import pandas as pd

        series = pd.Series(self.amplitude, index=pd.Index(self.frequency, name="frequency_hz"),
                           name=f"{self.quantity}_amplitude")
        return unit_frame(series, {"frequency_hz": "Hz", series.name: self.unit})

    def to_xarray(self):
        """An :class:`xarray.DataArray` over ``frequency`` [Hz], settings in attrs."""
        import xarray as xr

        attrs = {k: ("none" if v is None else v) for k, v in self.to_dict().items()
                 if k not in ("frequency_hz", "amplitude")}
        return xr.DataArray(self.amplitude, dims=("frequency",),
                            coords={"frequency": ("frequency", self.frequency, {"units": "Hz"})},
                            name=f"{self.quantity}_amplitude",
                            attrs={**attrs, "units": self.unit})


@dataclass(frozen=True)
class PowerSpectrum:
    """One-sided power spectral density (Welch, Hann, 50 % overlap).

    Attributes
    ----------
    frequency : ndarray
        [Hz].
    density : ndarray
        [unit^2/Hz], ``unit`` the SI unit of ``quantity``.
    quantity, measured, channel : str
    segments : int
        Segments asked for.
    detrend : {"linear", "mean"}
    highpass_hz : float or None
        Below it the density is zero [Hz].
    resolution_hz : float
    """

    frequency: np.ndarray
    density: np.ndarray
    quantity: str
    measured: str
    channel: str
    segments: int
    detrend: str
    highpass_hz: float | None
    resolution_hz: float

    @property
    def unit(self) -> str:
        """Unit of the density, ``(SI unit)^2/Hz``."""
        return f"({UNITS[self.quantity]})^2/Hz"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the fields (arrays as lists) and ``unit``."""
        d = {k: v for k, v in asdict(self).items() if k not in ("frequency", "density")}
        return jsonable({**d, "unit": self.unit, "frequency_hz": self.frequency.tolist(),
                         "density": self.density.tolist()})

    def to_pandas(self):
        """A :class:`pandas.Series` of the density indexed by ``frequency_hz``, named
        ``<quantity>_psd_<unit>`` (``velocity_psd_m2_s2_hz`` for (m/s)^2/Hz);
        ``attrs["units"]`` maps the name and the index to their units
        (docs/conventions.md), ``attrs["channel"]`` is the channel's name."""
        import pandas as pd

        series = pd.Series(self.density, index=pd.Index(self.frequency, name="frequency_hz"),
                           name=f"{self.quantity}_psd")
        series.attrs["channel"] = self.channel
        return unit_frame(series, {"frequency_hz": "Hz", series.name: self.unit})

    def to_xarray(self):
        """An :class:`xarray.DataArray` over ``frequency`` [Hz]."""
        import xarray as xr

        return xr.DataArray(self.density, dims=("frequency",),
                            coords={"frequency": ("frequency", self.frequency, {"units": "Hz"})},
                            name=f"{self.quantity}_psd", attrs={"units": self.unit})


def _highpass(freq: np.ndarray, given: float | None, integrated: bool) -> float | None:
    if given is not None:
        return number("highpass_hz", given, minimum=0.0)
    if integrated:
        return max(DEFAULT_HIGHPASS_HZ, 2 * float(freq[1]))
    return None


def _checks(channel: Channel, quantity: str | None, detrend: str) -> str:
    choice("detrend", detrend, DETRENDS)
    # samples as the readers require them (a Channel made in code is not read): finite and
    # within MAX_SAMPLE, so the spectra and PSDs stay finite
    _check_samples(np.asarray(channel.data, dtype=float), channel.source or channel.name,
                   UNITS[channel.quantity])
    return channel.quantity if quantity is None else choice("quantity", quantity, QUANTITIES)


def amplitude_spectrum(channel: Channel, *, quantity: str | None = None, window: str = "hann",
                       segments: int = 1, overlap: float = 0.5, highpass_hz: float | None = None,
                       detrend: str = "linear") -> Spectrum:
    """Peak-amplitude spectrum of ``quantity`` from a channel of any quantity.

    Parameters
    ----------
    channel : Channel
        Time response in SI units.
    quantity : {"displacement", "velocity", "acceleration"}, optional
        Quantity of the spectrum (default: the channel's own).
    window : {"hann", "rect", "flattop"}
        Window of each segment; amplitudes are corrected by its coherent gain.
    segments : int
        Segments averaged (>= 1; magnitude average, Welch-style with ``overlap``).
    overlap : float
        Fraction of a segment shared with the next, in [0, 1).
    highpass_hz : float, optional
        Below it the spectrum is zero [Hz] (>= 0; 0: only the DC bin of a
        converted spectrum). Default: ``max(0.5 Hz, 2 bins)`` for an
        integrated spectrum, none otherwise.
    detrend : {"linear", "mean"}
        Removed from each segment before the window.

    Returns
    -------
    Spectrum
    """
    from scipy.signal import detrend as sp_detrend
    from scipy.signal import get_window

    quantity = _checks(channel, quantity, detrend)
    choice("window", window, WINDOWS)
    segments = integer("segments", segments, minimum=1)
    overlap = number("overlap", overlap, minimum=0.0)
    if overlap >= 1:
        raise OptionError(f"{{overlap}}: must be below 1 (got {overlap:g})", "overlap")
    x = np.asarray(channel.data, dtype=float)
    n = x.size if segments == 1 else int(x.size / (1 + (segments - 1) * (1 - overlap)))
    if n < MIN_SAMPLES:
        raise OptionError(f"{{segments}} {segments}: too few samples per segment ({n}) in "
                          f"{channel.source or channel.name}", "segments")
    step = max(1, int(n * (1 - overlap)))
    w = np.ones(n) if window == "rect" else get_window(window, n, fftbins=True)
    gain = w.sum()
    freq = np.fft.rfftfreq(n, channel.dt)
    order = _ORDER[quantity] - _ORDER[channel.quantity]
    hp = _highpass(freq, highpass_hz, order < 0)
    scale = np.ones(freq.size, dtype=complex)
    if order:
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = (2j * np.pi * freq) ** order
        scale[0] = 0.0
    if hp is not None:
        scale[freq < hp] = 0.0
    kind = "linear" if detrend == "linear" else "constant"
    mags = []
    for k in range(segments):
        seg = sp_detrend(x[k * step:k * step + n], type=kind)
        spec = np.fft.rfft(seg * w) * 2.0 / gain
        spec[0] /= 2.0
        mags.append(np.abs(spec * scale))
    return Spectrum(freq, np.mean(mags, axis=0), quantity, window, float(freq[1]),
                    channel.quantity, channel.name, detrend, hp, segments)


def psd(channel: Channel, *, quantity: str | None = None, segments: int = 8,
        highpass_hz: float | None = None, detrend: str = "linear") -> PowerSpectrum:
    """One-sided power spectral density [unit^2/Hz] (Welch, Hann, 50 % overlap).

    Parameters
    ----------
    channel : Channel
    quantity : {"displacement", "velocity", "acceleration"}, optional
        Default: the channel's own.
    segments : int
        About this many segments are averaged (>= 1).
    highpass_hz : float, optional
        As for :func:`amplitude_spectrum`.
    detrend : {"linear", "mean"}
        Removed from each segment.

    Returns
    -------
    PowerSpectrum
    """
    from scipy.signal import welch

    quantity = _checks(channel, quantity, detrend)
    segments = integer("segments", segments, minimum=1)
    nper = max(8, channel.data.size // max(1, (segments + 1) // 2))
    freq, p = welch(channel.data, fs=1.0 / channel.dt, nperseg=min(nper, channel.data.size),
                    detrend="linear" if detrend == "linear" else "constant")
    order = _ORDER[quantity] - _ORDER[channel.quantity]
    hp = _highpass(freq, highpass_hz, order < 0)
    if order:
        with np.errstate(divide="ignore", invalid="ignore"):
            p = p * (2 * np.pi * freq) ** (2 * order)
        p[0] = 0.0
    if hp is not None:
        p[freq < hp] = 0.0
    return PowerSpectrum(freq, p, quantity, channel.quantity, channel.name, segments, detrend,
                         hp, float(freq[1]))


# ----------------------------------------------------------------- peaks
@dataclass(frozen=True)
class Peak:
    """One spectral peak, refined beyond the bin.

    Attributes
    ----------
    frequency_hz : float
        Frequency of the tone [Hz].
    amplitude : float
        Peak amplitude of the tone, SI units of the spectrum's quantity.
    prominence : float
        Prominence of the peak bin in the searched band (same units).
    bin : int
        Index of the peak bin.
    noise_floor : float
        The spectrum's noise floor at the peak bin (:func:`noise_floor`), same
        units as ``amplitude``.
    """

    frequency_hz: float
    amplitude: float
    prominence: float
    bin: int
    noise_floor: float = math.nan

    @property
    def snr(self) -> float:
        """``amplitude / noise_floor`` [-] (inf over a zero floor)."""
        if self.noise_floor > 0:
            return self.amplitude / self.noise_floor
        return math.inf if self.noise_floor == 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return jsonable({**asdict(self), "snr": self.snr})


@dataclass(frozen=True)
class PeakList:
    """Peaks of one spectrum, largest first (iterable, indexable like a list of Peak).

    Attributes
    ----------
    peaks : tuple of Peak
    quantity : str
    unit : str
        SI unit of the amplitudes.
    fmin_hz, fmax_hz : float
        The band searched [Hz] (after the DC bin and the high-pass).
    min_snr : float
        Peaks standing less than this factor above the noise floor were left out [-].
    below_noise : tuple of Peak
        Peaks left out by ``min_snr`` that are larger than the smallest peak
        kept (all of them when none is kept), largest first.
    """

    peaks: tuple[Peak, ...]
    quantity: str
    unit: str
    fmin_hz: float
    fmax_hz: float
    min_snr: float = 0.0
    below_noise: tuple[Peak, ...] = ()

    def __iter__(self):
        return iter(self.peaks)

    def __len__(self) -> int:
        return len(self.peaks)

    def __getitem__(self, i):
        return self.peaks[i]

    def __bool__(self) -> bool:
        return bool(self.peaks)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the settings and ``peaks``."""
        return jsonable({"quantity": self.quantity, "unit": self.unit, "fmin_hz": self.fmin_hz,
                         "fmax_hz": self.fmax_hz, "min_snr": self.min_snr,
                         "peaks": [p.to_dict() for p in self.peaks],
                         "below_noise": [p.to_dict() for p in self.below_noise]})

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per peak: ``frequency_hz``, and
        ``amplitude``, ``prominence`` and ``noise_floor`` with the suffix of
        :attr:`unit` (``amplitude_m_s``), ``bin``; ``attrs["units"]`` maps every column
        to its unit (docs/conventions.md)."""
        import pandas as pd

        names = ["frequency_hz", "amplitude", "prominence", "bin", "noise_floor"]
        frame = pd.DataFrame([asdict(p) for p in self.peaks], columns=names)
        return unit_frame(frame, {"frequency_hz": "Hz", "amplitude": self.unit,
                                  "prominence": self.unit, "bin": "1",
                                  "noise_floor": self.unit})


def _window_kernel(window: str, delta: np.ndarray | float) -> np.ndarray:
    """|W(delta)| / W(0) of the window for a tone delta bins off a bin centre."""
    d = np.asarray(delta, dtype=float)
    if window == "rect":
        return np.abs(np.sinc(d))
    if window == "hann":
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.abs(np.sinc(d) / (1 - d ** 2))
        return np.where(np.isclose(np.abs(d), 1.0), 0.5, k)
    return np.ones_like(d)  # flat top: amplitude is flat to 0.01 dB across a bin


def _offset(a: np.ndarray, i: int, window: str) -> float:
    """Offset of a tone from bin i, in bins, from the two largest bins (or a parabola)."""
    if not 0 < i < a.size - 1:
        return 0.0
    side = 1 if a[i + 1] >= a[i - 1] else -1
    r = a[i + side] / a[i]
    if window == "hann":      # |W(d-1)|/|W(d)| for the Hann kernel: d = (2r - 1)/(r + 1)
        return side * (2 * r - 1) / (r + 1)
    if window == "rect":      # sinc kernel: d = r/(1 + r)
        return side * r / (1 + r)
    if a[i - 1] > 0 and a[i + 1] > 0:
        l0, l1, l2 = np.log(a[i - 1]), np.log(a[i]), np.log(a[i + 1])
        den = l0 - 2 * l1 + l2
        return 0.5 * (l0 - l2) / den if den else 0.0
    return 0.0


def _band_bins(spec: Spectrum, lo: float, hi: float) -> tuple[int, int]:
    """First and one-past-last bin of the band, above the DC bin and the high-pass."""
    f = spec.frequency
    first = max(1, int(np.searchsorted(f, max(lo, spec.highpass_hz or 0.0), side="left")))
    return first, int(np.searchsorted(f, hi, side="right"))


def _floor(spec: Spectrum, first: int, last: int) -> np.ndarray:
    """The noise floor on bins ``first:last`` (``first`` >= 1: no DC bin)."""
    from scipy.ndimage import percentile_filter

    a = spec.amplitude[first:last]
    order = _ORDER[spec.quantity] - _ORDER.get(spec.measured, _ORDER[spec.quantity])
    conv = (2 * np.pi * spec.frequency[first:last]) ** order   # measured -> this quantity
    width = max(_FLOOR_MIN_BINS, int(_FLOOR_WIDTH * a.size) | 1)
    return conv * percentile_filter(a / conv, _FLOOR_QUANTILE, size=width, mode="nearest")


def noise_floor(spec: Spectrum, *, fmin: float = 0.0, fmax: float | None = None) -> np.ndarray:
    """Noise floor of an amplitude spectrum at each bin, SI units of its quantity.

    The running lower quartile of the amplitudes over 5 % of the band's bins
    (at least 41, edges padded with the edge value), computed on the spectrum
    converted back to the measured quantity (``spec.measured``, where sensor
    noise is white: a differentiated or integrated spectrum's noise rises as
    ``f^k``, which a running quantile would smear) and converted again. Tones
    and resonances narrower than three quarters of the window do not raise
    it. For white noise alone the largest bin of a spectrum of 10^5 bins
    stands about 6 times above it.

    Parameters
    ----------
    spec : Spectrum
    fmin, fmax : float
        Band [Hz] as for :func:`find_peaks`.

    Returns
    -------
    ndarray
        One value per bin of ``spec``; NaN outside the band, at the DC bin and
        below the high-pass.
    """
    lo, hi = band(fmin, fmax)
    first, last = _band_bins(spec, lo, hi)
    out = np.full(spec.frequency.size, math.nan)
    if last > first:
        out[first:last] = _floor(spec, first, last)
    return out


def find_peaks(spec: Spectrum, *, count: int = 5, prominence: float = 0.05,
               fmin: float = 0.0, fmax: float | None = None,
               min_snr: float = 0.0) -> PeakList:
    """Main peaks of an amplitude spectrum, refined beyond the bin, largest (refined
    amplitude) first.

    Frequency: the tone's offset from the peak bin from the ratio of the two
    largest bins, in closed form for the Hann (``d = (2r - 1)/(r + 1)``) and
    rectangular (``d = r/(1 + r)``) windows, a log-parabola for the flat top;
    amplitude: the peak bin divided by the window's response at that offset.
    Both are taken on the spectrum of the measured quantity (a converted
    spectrum's ``(2 pi f)^k`` would tilt the window's shape) and converted at
    the refined frequency: exact for a single tone away from 0 Hz and the
    Nyquist frequency.
    The DC bin, the bins below the spectrum's high-pass and the band's edge
    bins are never peaks. Each peak carries the :func:`noise_floor` at its
    bin; with ``min_snr`` > 0 only peaks standing at least that factor above
    it are kept (the larger ones left out are ``below_noise``), and the
    prominence is relative to the largest bin that stands above noise.

    Parameters
    ----------
    spec : Spectrum
    count : int
        At most this many peaks (>= 1).
    prominence : float
        Minimum prominence, as a fraction of the largest amplitude in the band
        (0 to 1).
    fmin, fmax : float
        Frequency band [Hz]: ``fmin >= 0``, ``fmax > fmin``; ``fmax`` None or
        ``inf`` for no upper limit (the Nyquist frequency).
    min_snr : float
        Least ratio of a peak's amplitude to the noise floor at its bin
        (>= 0; 0 keeps every peak).

    Returns
    -------
    PeakList
    """
    from scipy.signal import find_peaks as sp_find_peaks

    count = integer("count", count, minimum=1)
    prominence = number("prominence", prominence, minimum=0.0)
    if prominence > 1:
        raise OptionError(f"{{prominence}}: a fraction from 0 to 1 (got {prominence:g})",
                          "prominence")
    min_snr = number("min_snr", min_snr, minimum=0.0)
    lo, hi = band(fmin, fmax)
    f, a = spec.frequency, spec.amplitude
    first, last = _band_bins(spec, lo, hi)
    lo_hz = float(f[first]) if first < f.size else math.nan
    hi_hz = float(f[last - 1]) if last > 0 else math.nan
    seg = a[first:last]
    out: list[Peak] = []
    noisy: list[Peak] = []
    if seg.size >= 3 and seg.max() > 0:
        fl = _floor(spec, first, last)
        loud = seg[seg >= min_snr * fl]
        top = float(loud.max()) if loud.size else float(seg.max())
        idx, props = sp_find_peaks(seg, prominence=prominence * top)
        # refined on the spectrum of the measured quantity, where a tone has the window's own
        # shape; a converted spectrum's (2 pi f)^k tilts it (a 50 Hz bin tone read 50.145 Hz
        # as flat-top acceleration from displacement), then converted at the refined frequency
        order = _ORDER[spec.quantity] - _ORDER.get(spec.measured, _ORDER[spec.quantity])
        with np.errstate(divide="ignore", invalid="ignore"):
            measured = a / (2 * np.pi * f) ** order if order else a
        for j, prom in zip(idx, props["prominences"], strict=True):
            i = int(j) + first
            delta = float(np.clip(_offset(measured, i, spec.window), -0.5, 0.5))
            freq = float(f[i] + delta * spec.resolution_hz)
            amp = measured[i] / _window_kernel(spec.window, delta) * (2 * np.pi * freq) ** order
            pk = Peak(freq, float(amp), float(prom), i, float(fl[j]))
            (out if pk.amplitude >= min_snr * pk.noise_floor else noisy).append(pk)
        out = sorted(out, key=lambda p: -p.amplitude)[:count]  # by the refined amplitude
        smallest = out[-1].amplitude if out else 0.0
        noisy = sorted((p for p in noisy if p.amplitude > smallest),
                       key=lambda p: -p.amplitude)[:count]
    return PeakList(tuple(out), spec.quantity, spec.unit, lo_hz, hi_hz, min_snr, tuple(noisy))


# ----------------------------------------------------------------- campaign summary
@dataclass(frozen=True)
class SummaryRow:
    """One taxi run of a campaign summary: the largest peak of each spectrum that
    stands above noise.

    Amplitudes are single-sided peak amplitudes of a sinusoid (SI), NaN when
    the band holds no peak standing ``min_snr`` times above the noise floor
    (below noise); ratios are to the lowest speed with a peak above noise.

    Attributes
    ----------
    speed_m_s : float
        Taxi speed [m/s].
    file, channel : str
    displacement_amplitude_m : float
        [m].
    displacement_frequency_hz : float
        [Hz].
    velocity_amplitude_m_s : float
        [m/s].
    velocity_frequency_hz : float
        [Hz].
    acceleration_amplitude_m_s2 : float
        [m/s^2].
    acceleration_frequency_hz : float
        [Hz].
    displacement_ratio, velocity_ratio, acceleration_ratio : float
        Amplitude over the reference's (the lowest speed with a peak above
        noise) [-]; NaN below noise.
    displacement_snr, velocity_snr, acceleration_snr : float
        The peak's amplitude over the noise floor at its bin [-]; NaN below noise.
    """

    speed_m_s: float
    file: str
    channel: str
    displacement_amplitude_m: float
    displacement_frequency_hz: float
    velocity_amplitude_m_s: float
    velocity_frequency_hz: float
    acceleration_amplitude_m_s2: float
    acceleration_frequency_hz: float
    displacement_ratio: float = math.nan
    velocity_ratio: float = math.nan
    acceleration_ratio: float = math.nan
    displacement_snr: float = math.nan
    velocity_snr: float = math.nan
    acceleration_snr: float = math.nan

    def amplitude(self, quantity: str) -> float:
        """The peak amplitude of ``quantity`` (SI).

        Parameters
        ----------
        quantity : {"displacement", "velocity", "acceleration"}

        Returns
        -------
        float
        """
        return getattr(self, f"{quantity}_amplitude_{unit_suffix(UNITS[quantity])}")

    def frequency(self, quantity: str) -> float:
        """The frequency of the peak of ``quantity`` [Hz].

        Parameters
        ----------
        quantity : {"displacement", "velocity", "acceleration"}

        Returns
        -------
        float
        """
        return getattr(self, f"{quantity}_frequency_hz")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (the columns of ``summary.csv``)."""
        return jsonable(asdict(self))


@dataclass(frozen=True)
class CampaignSummary:
    """The paper's section 4.2 summary of a test campaign.

    Attributes
    ----------
    rows : tuple of SummaryRow
        One per taxi run, by speed.
    spectra : tuple of tuple of Spectrum
        For each row, its displacement, velocity and acceleration spectra.
    fmin_hz : float
        Lower edge of the peak band [Hz].
    fmax_hz : float
        Upper edge [Hz] (``inf``: none).
    highpass_hz : float or None
        High-pass given (None: the default of integrated spectra).
    window, detrend : str
    min_snr : float
        Least ratio of a used peak to the noise floor [-].
    reference_speeds_m_s : tuple of float
        Speed of the ratios' reference for displacement, velocity and
        acceleration [m/s]: the lowest with a peak above noise (NaN: none).
    below_noise : tuple of (float, str, Peak)
        Speed [m/s], quantity and largest peak of each spectrum whose largest
        peak in the band stands less than ``min_snr`` above the noise floor
        and is larger than the peak reported (or there is none above noise).
    """

    rows: tuple[SummaryRow, ...]
    spectra: tuple[tuple[Spectrum, ...], ...] = field(repr=False)
    fmin_hz: float = 0.0
    fmax_hz: float = math.inf
    highpass_hz: float | None = None
    window: str = "hann"
    detrend: str = "linear"
    min_snr: float = 0.0
    reference_speeds_m_s: tuple[float, ...] = (math.nan,) * 3
    below_noise: tuple[tuple[float, str, Peak], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: settings and ``rows`` (no spectra; ``fmax_hz`` None for none)."""
        return jsonable({"fmin_hz": self.fmin_hz,
                         "fmax_hz": None if math.isinf(self.fmax_hz) else self.fmax_hz,
                         "highpass_hz": self.highpass_hz, "window": self.window,
                         "detrend": self.detrend, "min_snr": self.min_snr,
                         "reference_speeds_m_s": dict(zip(QUANTITIES, self.reference_speeds_m_s,
                                                          strict=True)),
                         "below_noise": [{"speed_m_s": v, "quantity": q, **p.to_dict()}
                                         for v, q, p in self.below_noise],
                         "rows": [r.to_dict() for r in self.rows]})

    def to_pandas(self):
        """A :class:`pandas.DataFrame` of the rows (the ``summary.csv`` table), columns
        named as :class:`SummaryRow`'s fields (the unit in the name:
        ``velocity_amplitude_m_s``); ``attrs["units"]`` maps every column to its unit
        (docs/conventions.md)."""
        import pandas as pd

        names = [f.name for f in fields(SummaryRow)]
        frame = pd.DataFrame([asdict(r) for r in self.rows], columns=names)
        units = {"speed_m_s": "m/s", "file": "", "channel": "",
                 **{f"{q}_amplitude_{unit_suffix(UNITS[q])}": UNITS[q] for q in QUANTITIES},
                 **{f"{q}_frequency_hz": "Hz" for q in QUANTITIES},
                 **{f"{q}_{k}": "1" for q in QUANTITIES for k in ("ratio", "snr")}}
        return unit_frame(frame, units)

    def to_markdown(self) -> str:
        """The summary as a Markdown table, with its conventions stated."""
        hp = (f"{self.highpass_hz:g} Hz" if self.highpass_hz is not None else
              f"max({DEFAULT_HIGHPASS_HZ:g} Hz, 2 bins) for integrated spectra")
        top = "no upper limit" if math.isinf(self.fmax_hz) else f"{self.fmax_hz:g} Hz"
        refs = ", ".join(f"{q[0]}: " + ("none" if math.isnan(v) else f"{v:g} m/s")
                         for q, v in zip(QUANTITIES, self.reference_speeds_m_s, strict=True))
        skipped = {(v, q): p for v, q, p in self.below_noise}
        lines = ["# Test campaign summary", "",
                 "Largest peak of each amplitude spectrum (single-sided peak amplitude of a "
                 "sinusoid, SI units) standing at least "
                 f"{self.min_snr:g} times above the noise floor (running lower quartile), "
                 "and its frequency; ratio to the lowest speed with a peak above noise "
                 f"({refs}).",
                 f"Band {self.fmin_hz:g} Hz to {top}; {self.detrend} trend removed; "
                 f"high-pass {hp}; {self.window} window.", "",
                 "| V [m/s] | displacement [m] | f [Hz] | velocity [m/s] | f [Hz] | "
                 "acceleration [m/s^2] | f [Hz] | ratios d / v / a |",
                 "|---|---|---|---|---|---|---|---|"]

        def cells(r: SummaryRow, q: str) -> str:
            a = r.amplitude(q)
            if math.isnan(a):
                return "below noise | -"
            mark = " *" if (r.speed_m_s, q) in skipped else ""
            return f"{a:.4g}{mark} | {r.frequency(q):.4g}"

        def ratio(x: float) -> str:
            return "-" if math.isnan(x) else f"{x:.3g}"

        for r in self.rows:
            lines.append(f"| {r.speed_m_s:g} | " + " | ".join(cells(r, q) for q in QUANTITIES)
                         + f" | {ratio(r.displacement_ratio)} / {ratio(r.velocity_ratio)} / "
                         f"{ratio(r.acceleration_ratio)} |")
        if self.below_noise:
            lines += ["", f"Peaks below noise (less than {self.min_snr:g} times the noise "
                      "floor), not used; * marks a reported peak smaller than one of them:"]
            lines += [f"- {v:g} m/s, {q}: {p.amplitude:.4g} {UNITS[q]} at "
                      f"{p.frequency_hz:.4g} Hz ({p.snr:.3g} times the floor)"
                      for v, q, p in self.below_noise]
        return "\n".join(lines) + "\n"


def campaign_summary(runs: Iterable[Run], *, fmin: float = 0.0, fmax: float | None = None,
                     highpass_hz: float | None = None, window: str = "hann",
                     detrend: str = "linear", min_snr: float = NOISE_FACTOR,
                     progress: Any = None) -> CampaignSummary:
    """The paper's section 4.2 summary of the taxi runs of a campaign.

    For each run (taxi speed): the largest peak in the band of the
    displacement, velocity and acceleration amplitude spectra that stands at
    least ``min_snr`` times above the noise floor (:func:`noise_floor`), its
    frequency, and each one's ratio to the lowest speed with such a peak. A
    spectrum with none is below noise (NaN); larger peaks left out as noise
    are listed (``below_noise``). Writes nothing: the command line writes the
    tables and figures.

    Parameters
    ----------
    runs : iterable of Run
        A :class:`~shimmylab.testbench.files.Campaign` or its runs; impact
        runs are skipped.
    fmin, fmax : float
        Band of the peaks [Hz] (see :func:`find_peaks`).
    highpass_hz : float, optional
        See :func:`amplitude_spectrum`.
    window : {"hann", "rect", "flattop"}
    detrend : {"linear", "mean"}
    min_snr : float
        Least ratio of a used peak to the noise floor at its bin (>= 0; 0 uses
        the largest peak whatever the noise).
    progress : callable, optional
        ``progress(stage, done, total)`` after each run read and each run
        analysed.

    Returns
    -------
    CampaignSummary
    """
    lo, hi = band(fmin, fmax)
    choice("window", window, WINDOWS)
    choice("detrend", detrend, DETRENDS)
    if highpass_hz is not None:
        number("highpass_hz", highpass_hz, minimum=0.0)
    min_snr = number("min_snr", min_snr, minimum=0.0)
    taxi = [r for r in runs if r.test == "taxi"]
    if not taxi:
        raise InputError("summary: the campaign has no taxi runs")
    loaded = []
    for i, r in enumerate(taxi):  # every file is read (and checked) first
        loaded.append(r.load())
        if progress is not None:
            progress("reading runs", i + 1, len(taxi))
    rows, spectra = [], []
    noisy: list[tuple[float, str, Peak]] = []
    for i, (run, ch) in enumerate(zip(taxi, loaded, strict=True)):
        if progress is not None:
            progress("spectra and peaks", i, len(taxi))
        values: dict[str, float] = {}
        specs = []
        for q in QUANTITIES:
            s = amplitude_spectrum(ch, quantity=q, window=window, highpass_hz=highpass_hz,
                                   detrend=detrend)
            specs.append(s)
            found = find_peaks(s, count=1, fmin=lo, fmax=hi, min_snr=min_snr)
            peak = found[0] if found else None
            values[f"{q}_amplitude_{unit_suffix(UNITS[q])}"] = peak.amplitude if peak else math.nan
            values[f"{q}_frequency_hz"] = peak.frequency_hz if peak else math.nan
            values[f"{q}_snr"] = peak.snr if peak else math.nan
            if found.below_noise:
                noisy.append((run.speed_m_s, q, found.below_noise[0]))
        rows.append(SummaryRow(run.speed_m_s, run.file, run.channel, **values))
        spectra.append(tuple(specs))
    refs = {}
    for q in QUANTITIES:   # the lowest speed whose peak stands above noise
        above = [r for r in rows if r.amplitude(q) > 0]
        refs[q] = min(above, key=lambda r: r.speed_m_s) if above else None

    def ratio(row: SummaryRow, q: str) -> float:
        ref = refs[q]
        return row.amplitude(q) / ref.amplitude(q) if ref is not None else math.nan

    ratios: list[dict[str, Any]] = [{f"{q}_ratio": ratio(r, q) for q in QUANTITIES}
                                    for r in rows]
    rows = [replace(r, **x) for r, x in zip(rows, ratios, strict=True)]
    speeds = tuple(math.nan if (ref := refs[q]) is None else ref.speed_m_s for q in QUANTITIES)
    return CampaignSummary(tuple(rows), tuple(spectra), lo, hi, highpass_hz, window, detrend,
                           min_snr, speeds, tuple(noisy))
