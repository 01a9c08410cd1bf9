"""Test data files: vibrometer readers and writers, units, campaign manifests.

Quantities are ``displacement`` [m], ``velocity`` [m/s] and ``acceleration``
[m/s^2]; every reader converts the units a file declares to these SI units
(or refuses a unit it cannot interpret, naming it). Spectra and peaks are in
:mod:`shimmylab.testbench.spectra`.

Readers:

* **UFF** datasets 58 and 58b (ASCII or binary, through pyuff) holding time
  responses (function type 1, or 0 with a time abscissa).

  - *Structure*: the record delimiters are checked before pyuff parses the
    file, and every record must hold the number of points it declares (record
    7, field 2): a record cut short, with or without its closing ``-1``, is
    refused with its number and name and the word "truncated".
  - *Quantity*: from the ordinate specific data type (record 9: 8
    displacement, 11 velocity, 12 acceleration) or, for a "general" or
    "unknown" type (1 or 0, common in exports), from the ordinate axis units
    label; a label and a type that disagree are refused. A record that
    declares neither takes ``assume_quantity`` (the CLI's ``--quantity``).
  - *Units*: the ordinate axis units label (record 9, field 6: ``m/s``,
    ``mm/s``, ``um``, ``g``, ``m/s^2``, ``in/s`` ...) takes precedence, as
    the format says; without one, the length and force unit exponents
    (record 9, fields 2-3; implied ``length 1`` for the types 8/11/12) with the
    factors of the last units dataset 164 before the record (SI if none).
    The abscissa is a time in s, or in the unit its label names (``ms``).
* **CSV**: a header row ``t [s],NAME [UNIT],...`` then one row per sample;
  the unit of each channel (any of the labels above) gives its quantity and
  scale. Time steps must be uniform (to 1e-6 relative) and samples finite.
  A UTF-8 byte-order mark is accepted. Every line ends with a line end: a
  last line without one is refused as truncated (a file cut short, perhaps
  inside a number), naming its line.
* **Samples** (both formats), in SI units, must be finite and of magnitude at
  most :data:`MAX_SAMPLE` = 1e100 (m, m/s or m/s^2): far beyond any
  measurement, and low enough that squares, sums over the samples and the
  spectra of the converted quantities stay inside float64 (1.8e308).
* A **campaign manifest** (TOML) lists runs::

      [[run]]
      file = "v05.uff"        # relative to the manifest
      channel = "strut_y"     # channel name (UFF: its record name; CSV: column)
      speed_m_s = 5.0
      notes = "smooth runway"
      test = "taxi"           # or "impact": a free decay after an impact
      quantity = "velocity"   # optional: for records that declare no quantity

  Other keys are refused (with the nearest known key). Two taxi runs at the
  same speed are refused (the summary has one row and one figure per taxi
  speed); impact runs may repeat a speed (the damping extrapolation uses the
  repeats for its uncertainty).

A source that is a folder, a FIFO or a device is refused (never waited on).
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shimmylab.errors import InputError, suggest
from shimmylab.results import unit_frame
from shimmylab.testbench._checks import OptionError, choice, esc

__all__ = ["Unit", "Channel", "Recording", "Run", "Campaign", "read_uff", "write_uff", "read_csv",
           "write_csv", "read_channels", "read_manifest", "parse_unit", "QUANTITIES", "UNITS",
           "G_N", "MIN_SAMPLES", "MAX_SAMPLE", "RUN_KEYS"]

QUANTITIES = ("displacement", "velocity", "acceleration")
UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2"}
G_N = 9.80665  # standard gravity [m/s^2]: the unit "g"
MIN_SAMPLES = 8
# Largest sample magnitude read [SI unit]. No instrument measures anything near it; a
# value beyond it is a corrupt or mis-scaled file. It keeps x**2 (1e200) times any sample
# count or spectral scale factor (window gains, (2 pi f)^2 to 1e20 and more) below the
# float64 maximum 1.8e308, so spectra, PSDs and figures of read data stay finite.
MAX_SAMPLE = 1e100
RUN_KEYS = ("file", "channel", "speed_m_s", "notes", "test", "quantity")
_UFF_TYPES = {8: "displacement", 11: "velocity", 12: "acceleration"}
_UFF_CODES = {v: k for k, v in _UFF_TYPES.items()}
_ORDER = {"displacement": 0, "velocity": 1, "acceleration": 2}
_LENGTHS = {"mil": 2.54e-5, "mm": 1e-3, "cm": 1e-2, "um": 1e-6, "nm": 1e-9, "km": 1e3,
            "inch": 0.0254, "in": 0.0254, "ft": 0.3048, "m": 1.0}
_PER_TIME = {"": 0, "/s": 1, "/sec": 1, "s^-1": 1, "s-1": 1, "/s^2": 2, "/s2": 2, "/s/s": 2,
             "/sec^2": 2, "/sec2": 2, "s^-2": 2, "s-2": 2}
_TIMES = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6}


@dataclass(frozen=True)
class Unit:
    """A unit label interpreted.

    Attributes
    ----------
    label : str
        As written.
    quantity : {"displacement", "velocity", "acceleration"}
    factor : float
        SI value = value in this unit * ``factor`` (e.g. 1e-3 for mm/s).
    """

    label: str
    quantity: str
    factor: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return asdict(self)


def parse_unit(label: str) -> Unit | None:
    """Quantity and SI factor of a unit label, or None if it is not one of ours.

    Parameters
    ----------
    label : str
        A length (``m``, ``mm``, ``cm``, ``um``/``µm``, ``nm``, ``in``, ``mil``,
        ``ft``), optionally per second or per second squared (``/s``,
        ``/s^2``, ``/s2``, ``/s²``, ``/s/s``, `` s^-1``, `` s^-2``), or ``g``
        (standard gravity, 9.80665 m/s^2); ``ips`` is in/s. Case is ignored.

    Returns
    -------
    Unit or None
    """
    s = (label.strip().replace("\u00b5", "u").replace("\u03bc", "u").replace("\u00b2", "^2")
         .replace("**", "^").lower())
    if s in ("g", "gn", "g0", "g_n"):
        return Unit(label, "acceleration", G_N)
    if s == "ips":
        return Unit(label, "velocity", 0.0254)
    for name, factor in _LENGTHS.items():
        if s.startswith(name):
            rest = re.sub(r"^[\s.*\u00b7]+(?=s)", "", s[len(name):])
            rest = re.sub(r"\s+", "", rest)
            order = _PER_TIME.get(rest)
            if order is None:
                return None
            return Unit(label, QUANTITIES[order], factor)
    return None


@dataclass
class Channel:
    """One measured time response, in SI units.

    Attributes
    ----------
    name : str
    quantity : {"displacement", "velocity", "acceleration"}
    dt : float
        Sample interval [s].
    data : ndarray
        Samples in SI units of the quantity (m, m/s or m/s^2).
    source : str
        File (and record) it came from.
    quantity_source : str
        Where the quantity came from: ``"ordinate data type"``, ``"unit
        label"``, ``"csv header"``, ``"assumed"`` (``assume_quantity``) or
        ``"given"`` (made in code).
    declared_unit : str
        The unit as the file declares it (label, or exponents and dataset 164).
    scale_to_si : float
        Factor applied to the file's values to get SI units.
    """

    name: str
    quantity: str
    dt: float
    data: np.ndarray
    source: str = ""
    quantity_source: str = "given"
    declared_unit: str = ""
    scale_to_si: float = 1.0

    @property
    def unit(self) -> str:
        """SI unit of the samples."""
        return UNITS[self.quantity]

    @property
    def t(self) -> np.ndarray:
        """Sample times [s], from 0."""
        return np.arange(self.data.size) * self.dt

    def to_dict(self, *, data: bool = True) -> dict[str, Any]:
        """JSON-ready dict of the fields (``data=False``: without the samples).

        Parameters
        ----------
        data : bool
            Include the samples (a list, SI units).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {
            "name": self.name, "quantity": self.quantity, "unit": self.unit, "dt_s": self.dt,
            "samples": int(self.data.size), "source": self.source,
            "quantity_source": self.quantity_source, "declared_unit": self.declared_unit,
            "scale_to_si": self.scale_to_si}
        if data:
            out["data"] = [float(v) for v in self.data]
        return out

    def to_pandas(self):
        """The samples as a :class:`pandas.Series` indexed by time ``t_s`` [s], named
        ``<name>_<unit>`` (``acc1_m_s2``: the channel's name with the suffix of its SI
        unit, docs/conventions.md); ``attrs["units"]`` maps the name and the index to
        their units, ``attrs["channel"]`` is the channel's name."""
        import pandas as pd

        series = pd.Series(self.data, index=pd.Index(self.t, name="t_s"), name=self.name)
        series.attrs["channel"] = self.name
        return unit_frame(series, {"t_s": "s", self.name: self.unit})

    def to_xarray(self):
        """The samples as an :class:`xarray.DataArray` over ``t`` [s], units in attrs."""
        import xarray as xr

        return xr.DataArray(self.data, dims=("t",), coords={"t": ("t", self.t, {"units": "s"})},
                            name=self.name, attrs={"units": self.unit, "quantity": self.quantity,
                                                   "source": self.source})


@dataclass(frozen=True)
class Recording:
    """The channels of one file (iterable, indexable like a list of :class:`Channel`).

    Attributes
    ----------
    path : str
    channels : tuple of Channel
    """

    path: str
    channels: tuple[Channel, ...]

    def __iter__(self):
        return iter(self.channels)

    def __len__(self) -> int:
        return len(self.channels)

    def __getitem__(self, i):
        return self.channels[i]

    @property
    def names(self) -> list[str]:
        """Channel names, in file order."""
        return [c.name for c in self.channels]

    def channel(self, name: str) -> Channel:
        """The channel called ``name``; refused if absent or not unique.

        Parameters
        ----------
        name : str
            Channel name (UFF: the record's ID line 1; CSV: the column name).

        Returns
        -------
        Channel
        """
        found = [c for c in self.channels if c.name == name]
        if len(found) == 1:
            return found[0]
        if found:
            where = "; ".join(c.source for c in found)
            raise InputError(f"file {self.path}: channel '{name}' appears {len(found)} times "
                             f"({where})")
        raise InputError(f"file {self.path}: no channel '{name}' (channels: "
                         f"{', '.join(self.names)})")

    def to_dict(self, *, data: bool = True) -> dict[str, Any]:
        """JSON-ready dict: ``path`` and ``channels`` (see :meth:`Channel.to_dict`).

        Parameters
        ----------
        data : bool
            Include the samples.

        Returns
        -------
        dict
        """
        return {"path": self.path, "channels": [c.to_dict(data=data) for c in self.channels]}

    def to_pandas(self):
        """A :class:`pandas.DataFrame` of the channels over time ``t_s`` [s].

        One column per channel, named as :meth:`Channel.to_pandas` names it
        (``acc1_m_s2``); ``attrs["units"]`` maps every column and the index to its
        unit. Channels of different lengths or sample intervals are aligned on time
        (missing samples NaN).
        """
        import pandas as pd

        series = [c.to_pandas() for c in self.channels]
        frame = pd.concat(series, axis=1)
        frame.attrs = {"source": self.path,
                       "units": {k: v for s in series for k, v in s.attrs["units"].items()}}
        return frame

    def to_xarray(self):
        """An :class:`xarray.Dataset`, one variable per channel (its own time axis
        ``t_<name>`` if the channels do not share one)."""
        import xarray as xr

        same = len({(c.dt, c.data.size) for c in self.channels}) == 1
        arrays = {}
        for i, c in enumerate(self.channels):
            a = c.to_xarray()
            if not same:
                a = a.rename({"t": f"t_{i}"})
            arrays[c.name if c.name not in arrays else f"{c.name}_{i}"] = a
        return xr.Dataset(arrays, attrs={"source": self.path})


def _source_file(path: str) -> Path:
    """``path`` if it is a regular file; refuse a missing file, a folder, a FIFO, a device."""
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        raise InputError(f"file {path}: no such file") from None
    except OSError as exc:
        raise InputError(f"file {path}: cannot read file ({exc.__class__.__name__})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"file {path}: is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise InputError(f"file {path}: is not a regular file (a FIFO, socket or device is "
                         "not read)")
    return p


def _check_samples(data: np.ndarray, where: str, unit: str, first_line: int | None = None
                   ) -> None:
    """Refuse non-finite samples, samples beyond ``MAX_SAMPLE`` and too few samples.

    ``first_line``: file line of sample 0 (CSV), to name the line of a bad sample.
    """
    with np.errstate(invalid="ignore"):
        bad = np.nonzero(~(np.abs(data) <= MAX_SAMPLE))[0]
    if bad.size:
        i = int(bad[0])
        at = f"line {first_line + i}: sample {i}" if first_line is not None else f"sample {i}"
        v = float(data[i])
        if not math.isfinite(v):
            raise InputError(f"{where}: {at} is not a finite number")
        raise InputError(f"{where}: {at} is {v:.6g} {unit}: beyond the readable magnitude "
                         f"{MAX_SAMPLE:g} {unit} (a corrupt or mis-scaled file; larger values "
                         "overflow their squares and spectra)")
    if data.size < MIN_SAMPLES:
        raise InputError(f"{where}: too few samples ({data.size}; at least {MIN_SAMPLES})")


# ----------------------------------------------------------------- UFF
_TAG = b"    -1"


@dataclass(frozen=True)
class _Block:
    number: int          # 1-based record number in the file
    start: int           # byte offset of the opening '-1'
    end: int             # byte offset of the closing '-1'
    kind: int            # dataset number (-1 if unreadable)
    name: str            # ID line 1 of a dataset 58


def _tags(raw: bytes) -> list[int]:
    """Offsets of the ``    -1`` delimiters, by the rule pyuff applies."""
    out, i, n = [], -1, len(raw)
    while (i := raw.find(_TAG, i + 1)) != -1:
        j = i + 6
        if j == n or raw[j] in (10, 13) or (i + 80 < n and raw[j:i + 80] == b" " * 74):
            out.append(i)
    return out


def _decode(line: bytes) -> str:
    try:
        return line.decode("utf-8")
    except UnicodeDecodeError:
        return line.decode("latin-1")  # labels such as m/s\xb2 from older exports


def _scan_uff(raw: bytes, path: str) -> list[_Block]:
    """Record boundaries of a UFF file; refuse a file that ends inside a record."""
    tags = _tags(raw)
    if not tags:
        raise InputError(f"file {path}: not a UFF file (no '    -1' record delimiter)")
    blocks = []
    for k in range(0, len(tags), 2):
        number = k // 2 + 1
        start = tags[k]
        lines = raw[start:tags[k + 1] if k + 1 < len(tags) else len(raw)].splitlines()
        try:
            kind = int(lines[1][:6])
        except (IndexError, ValueError):
            kind = -1
        name = _decode(lines[2]).strip() if kind == 58 and len(lines) > 2 else ""
        label = f"record {number}" + (f" ('{name}')" if name else "")
        if k + 1 >= len(tags):
            raise InputError(f"file {path}: {label}: truncated: the file ends inside it "
                             f"({len(raw) - start} bytes after its start at byte {start}, "
                             "no closing '-1')")
        if kind == -1:
            raise InputError(f"file {path}: {label} (byte {start}): no dataset number after "
                             "'-1' (corrupt)")
        blocks.append(_Block(number, start, tags[k + 1], kind, name))
    return blocks


def _label(text: Any) -> str:
    s = str(text or "").strip()
    return "" if s.upper() == "NONE" else s


def _raw_units_label(raw: bytes, block: _Block) -> str | None:
    """Ordinate units label read from the raw header (record 9, field 6), any encoding."""
    lines = raw[block.start:block.end].splitlines()
    if len(lines) < 11:
        return None
    return _label(_decode(lines[10])[46:])


def _units_164(ds: dict, where: str) -> tuple[float, float, str]:
    factors = []
    for key in ("length", "force"):
        v = float(ds.get(key, 1.0))
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{where}: units dataset 164: {key} factor {v:g} must be positive")
        factors.append(v)
    text = str(ds.get("units_description", "")).strip() or f"units code {ds.get('units_code')}"
    return factors[0], factors[1], text


def _uff_channel(ds: dict, where: str, units: tuple[float, float, str] | None,
                 raw_label: str | None, assume_quantity: str | None) -> Channel:
    func = int(ds.get("func_type", -1))
    if func not in (0, 1):
        raise InputError(f"{where}: function type {func} is not a time response (1)")
    # ---- abscissa: a time
    a_type = int(ds.get("abscissa_spec_data_type", 0))
    a_label = _label(ds.get("abscissa_axis_units_lab"))
    if a_label:
        time_factor = _TIMES.get(a_label.lower())
        if time_factor is None:
            raise InputError(f"{where}: abscissa unit '{a_label}' is not a time (s, ms, us)")
    elif a_type == 17 or (func == 1 and a_type in (0, 1)):
        time_factor = 1.0
    else:
        raise InputError(f"{where}: abscissa data type {a_type} is not time (17)")
    if int(ds.get("ord_data_type", 4)) in (5, 6):
        raise InputError(f"{where}: complex ordinate values in a time response")
    # ---- points: declared against held
    data = np.asarray(ds["data"], dtype=float)
    declared = int(ds.get("num_pts", data.size))
    if data.size != declared:
        state = "truncated" if data.size < declared else "more than declared"
        raise InputError(f"{where}: declares {declared} points, holds {data.size} ({state})")
    if int(ds.get("abscissa_spacing", 1)) == 1:
        dt = float(ds.get("abscissa_inc", 0.0)) * time_factor
    else:
        x = np.asarray(ds.get("x", []), dtype=float) * time_factor
        dt = float((x[-1] - x[0]) / (x.size - 1)) if x.size > 1 else 0.0
        if x.size > 1 and np.max(np.abs(x - x[0] - np.arange(x.size) * dt)) > 0.01 * abs(dt):
            raise InputError(f"{where}: uneven abscissa: samples are not uniform in time "
                             "(to 1 % of a step)")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{where}: abscissa increment must be positive (got {dt:g})")
    # ---- ordinate: quantity and unit
    direction = abs(int(ds.get("rsp_dir", 0)))
    if direction in (4, 5, 6):
        raise InputError(f"{where}: response direction {ds.get('rsp_dir')} is a rotation; only "
                         "translations are read")
    code = int(ds.get("ordinate_spec_data_type", -1))
    if code not in _UFF_TYPES and code not in (0, 1):
        raise InputError(f"{where}: ordinate data type {code} is not displacement (8), "
                         "velocity (11), acceleration (12) or general (0/1)")
    label = _label(ds.get("ordinate_axis_units_lab"))
    if "\ufffd" in label and raw_label:
        label = raw_label
    from_type = _UFF_TYPES.get(code)
    from_label = None
    if label:
        parsed = parse_unit(label)
        if parsed is None:
            raise InputError(f"{where}: ordinate unit '{label}' cannot be interpreted as a "
                             "displacement, velocity or acceleration (use m, mm, um, m/s, mm/s, "
                             "m/s^2, g, ...)")
        from_label, factor = parsed.quantity, parsed.factor
        if from_type and from_label != from_type:
            raise InputError(f"{where}: ordinate unit '{label}' ({from_label}) contradicts its "
                             f"data type {code} ({from_type})")
        declared_unit = label
    else:
        length_f, force_f, system = units if units else (1.0, 1.0, "SI")
        if from_type:
            exps = (1, 0, 0)  # Addendum A: translational displacement, velocity, acceleration
        else:
            exps = (int(ds.get("ordinate_len_unit_exp", 0)),
                    int(ds.get("ordinate_force_unit_exp", 0)),
                    int(ds.get("ordinate_temp_unit_exp", 0)))
            if exps != (1, 0, 0) and exps != (0, 0, 0):
                raise InputError(f"{where}: ordinate unit exponents (length {exps[0]}, force "
                                 f"{exps[1]}, temperature {exps[2]}) are not those of a "
                                 "displacement, velocity or acceleration")
            if exps == (0, 0, 0) and units and length_f != 1.0:
                raise InputError(f"{where}: general ordinate with no unit label and no unit "
                                 "exponents: its length unit is unknown")
        factor = 1.0 / length_f ** exps[0]
        declared_unit = ("SI, no unit label" if factor == 1.0 else
                         f"no unit label; length unit of dataset 164 '{system}' = "
                         f"{1 / length_f:g} m")
    quantity = from_type or from_label or assume_quantity
    if quantity is None:
        raise OptionError(f"{esc(where)}: ordinate data type {code} (general) and no unit label: "
                          "the measured quantity is unknown; give it with {assume_quantity}",
                          "assume_quantity")
    source = ("ordinate data type" if from_type else "unit label" if from_label else "assumed")
    with np.errstate(over="ignore"):
        data = data * factor
    _check_samples(data, where, UNITS[quantity])
    if not from_label:
        declared_unit = f"{UNITS[quantity]} ({declared_unit})"
    name = str(ds.get("id1", "")).strip() or where.rsplit(": ", 1)[-1]
    return Channel(name, quantity, dt, data, where, source, declared_unit, factor)


def read_uff(path: str, *, assume_quantity: str | None = None) -> Recording:
    """Time responses from the datasets 58/58b of a UFF file, in SI units.

    Parameters
    ----------
    path : str
        The ``.uff``/``.unv`` file.
    assume_quantity : {"displacement", "velocity", "acceleration"}, optional
        Measured quantity of records that declare none (a general ordinate
        type with no unit label); such records are refused without it.

    Returns
    -------
    Recording
        One :class:`Channel` per dataset 58, in file order.

    Raises
    ------
    InputError
        A file that is not a regular file, a truncated file or record (named
        by number and name, with "truncated"), a record that is not a time
        response, a unit that cannot be interpreted, or a quantity unknown.
    """
    import pyuff

    if assume_quantity is not None:
        choice("assume_quantity", assume_quantity, QUANTITIES)
    raw = _source_file(path).read_bytes()
    blocks = _scan_uff(raw, path)
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
    except Exception as exc:  # pyuff raises many kinds for broken files
        raise InputError(f"file {path}: not a readable UFF file "
                         f"({exc.__class__.__name__})") from None
    if types != [b.kind for b in blocks]:
        raise InputError(f"file {path}: not a readable UFF file (its record structure is "
                         "corrupt)")
    channels, units = [], None
    for block in blocks:
        where = f"file {path}: record {block.number}" + (f" ('{block.name}')" if block.name else "")
        if block.kind not in (58, 164):
            continue
        try:
            ds = uff.read_sets(block.number - 1)
        except Exception as exc:
            raise InputError(f"{where}: truncated or corrupt ({exc.__class__.__name__})") from None
        if block.kind == 164:
            units = _units_164(ds, where)
            continue
        channels.append(_uff_channel(ds, where, units, _raw_units_label(raw, block),
                                     assume_quantity))
    if not channels:
        raise InputError(f"file {path}: no dataset 58 (time response) in the file")
    return Recording(str(path), tuple(channels))


def write_uff(path: str, channels: list[Channel], *, binary: bool = True) -> None:
    """Write channels as datasets 58b (or 58) time responses, SI units, atomically.

    The UFF format stores the sample interval with 6 significant digits
    (E13.5).

    Parameters
    ----------
    path : str
        Output file.
    channels : list of Channel
        Written in order; the record name (ID line 1) is the channel name.
    binary : bool
        58b (binary) records, else ASCII 58.
    """
    import pyuff

    from shimmylab._io import atomic_path

    with atomic_path(path) as tmp:
        tmp.unlink(missing_ok=True)
        uff = pyuff.UFF(str(tmp))
        for i, ch in enumerate(channels):
            ds = pyuff.prepare_58(
                binary=1 if binary else 0, id1=ch.name, id2=f"shimmylab {ch.quantity}",
                id3="", id4="", id5="", func_type=1, rsp_node=i + 1, rsp_dir=2, ref_node=0,
                ref_dir=0, ord_data_type=4, num_pts=ch.data.size, abscissa_spacing=1,
                abscissa_min=0.0, abscissa_inc=ch.dt, abscissa_spec_data_type=17,
                ordinate_spec_data_type=_UFF_CODES[ch.quantity],
                ordinate_axis_units_lab=ch.unit, abscissa_axis_units_lab="s",
                abscissa_len_unit_exp=0, abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0,
                ordinate_len_unit_exp=1, ordinate_force_unit_exp=0, ordinate_temp_unit_exp=0,
                orddenom_spec_data_type=0, orddenom_len_unit_exp=0, orddenom_force_unit_exp=0,
                orddenom_temp_unit_exp=0, orddenom_axis_units_lab="",
                z_axis_spec_data_type=0, z_axis_len_unit_exp=0, z_axis_force_unit_exp=0,
                z_axis_temp_unit_exp=0, z_axis_axis_units_lab="", z_axis_value=0.0,
                data=np.asarray(ch.data, dtype=float), x=ch.t)
            uff.write_sets(ds, mode="add")


# ----------------------------------------------------------------- CSV
def _header(cell: str, where: str) -> tuple[str, str]:
    cell = cell.strip()
    if "[" not in cell or not cell.endswith("]"):
        raise InputError(f"{where}: header '{cell}' must be 'NAME [UNIT]'")
    name, unit = cell[:-1].split("[", 1)
    return name.strip(), unit.strip()


def read_csv(path: str) -> Recording:
    """Channels from a CSV file ``t [s],NAME [UNIT],...``, in SI units.

    Parameters
    ----------
    path : str
        The file; UTF-8, with or without a byte-order mark. The first column
        is time (``t [s]`` or ``t [ms]``); each further column a channel whose
        unit (see :func:`parse_unit`) gives its quantity and scale.

    Returns
    -------
    Recording

    Raises
    ------
    InputError
        A bad header or unit, a line that is not numbers, a last line with no
        line end (truncated), non-uniform time, or samples that are not
        finite or beyond :data:`MAX_SAMPLE` (file and line named).
    """
    p = _source_file(path)
    try:
        with open(p, newline="", encoding="utf-8-sig") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"file {path}: cannot read file ({exc.__class__.__name__})") from None
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if text and not text.endswith(("\n", "\r")) and len(rows) >= 2:
        raise InputError(f"file {path}: line {len(rows)}: truncated: the last line has no line "
                         "end (the file was cut short, perhaps inside a number; if it is "
                         "complete, end it with a line break)")
    if len(rows) < 2:
        raise InputError(f"file {path}: needs a header row and samples")
    where = f"file {path}: line 1"
    head = [_header(c, where) for c in rows[0]]
    if len(head) < 2 or head[0][0] != "t" or head[0][1] not in _TIMES:
        raise InputError(f"{where}: the first column must be 't [s]' and at least one "
                         "channel must follow")
    names = [n for n, _ in head[1:]]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise InputError(f"{where}: channel '{dup}' appears {names.count(dup)} times")
    units = []
    for name, unit in head[1:]:
        parsed = parse_unit(unit)
        if parsed is None:
            raise InputError(f"{where}: channel '{name}' has unit '{unit}', which cannot be "
                             "interpreted as a displacement, velocity or acceleration (use m, "
                             "mm, m/s, mm/s, m/s^2, g, ...)")
        units.append(parsed)
    try:
        values = np.array(rows[1:], dtype=float)
        ok = values.ndim == 2 and values.shape[1] == len(head) and np.isfinite(values).all()
    except ValueError:
        ok = False
    if not ok:  # find the first bad line, for the message
        for i, row in enumerate(rows[1:], start=2):
            if len(row) != len(head):
                raise InputError(f"file {path}: line {i}: {len(row)} columns, expected "
                                 f"{len(head)}")
            for cell in row:
                try:
                    v = float(cell)
                except ValueError:
                    raise InputError(f"file {path}: line {i}: '{cell}' is not a number") from None
                if not math.isfinite(v):
                    raise InputError(f"file {path}: line {i}: sample is not a finite number "
                                     f"({cell})")
        raise InputError(f"file {path}: samples cannot be read as numbers")
    t = values[:, 0] * _TIMES[head[0][1]]
    steps = np.diff(t)
    if steps.size == 0 or not np.all(steps > 0):
        raise InputError(f"file {path}: time must increase")
    dt = float(np.mean(steps))
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"file {path}: time step {dt:g} s must be finite and positive")
    worst = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[worst] - dt) > 1e-6 * dt:
        raise InputError(f"file {path}: line {worst + 3}: time steps are not uniform "
                         f"({steps[worst]:.6g} s against {dt:.6g} s)")
    out = []
    for j, ((name, unit), parsed) in enumerate(zip(head[1:], units, strict=True), start=1):
        with np.errstate(over="ignore"):
            data = values[:, j] * parsed.factor
        _check_samples(data, f"file {path}: channel {name}", UNITS[parsed.quantity],
                       first_line=2)
        out.append(Channel(name, parsed.quantity, dt, data, f"file {path}: {name}", "csv header",
                           unit, parsed.factor))
    return Recording(str(path), tuple(out))


def write_csv(path: str, channels: list[Channel]) -> None:
    """Write channels of one time base as CSV (``t [s]`` then ``NAME [UNIT]``), atomically.

    Parameters
    ----------
    path : str
        Output file.
    channels : list of Channel
        Same sample interval and length; values written in SI units, full
        precision.
    """
    from shimmylab._io import atomic_path

    n = channels[0].data.size
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["t [s]", *(f"{c.name} [{c.unit}]" for c in channels)])
        for i in range(n):
            writer.writerow([repr(i * channels[0].dt), *(repr(float(c.data[i]))
                                                          for c in channels)])


def read_channels(path: str, *, assume_quantity: str | None = None) -> Recording:
    """UFF (``.uff``, ``.unv``) or CSV (``.csv``) by the extension.

    Parameters
    ----------
    path : str
    assume_quantity : str, optional
        Measured quantity of UFF records that declare none (see :func:`read_uff`).

    Returns
    -------
    Recording
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".uff", ".unv"):
        return read_uff(path, assume_quantity=assume_quantity)
    if suffix == ".csv":
        return read_csv(path)
    raise InputError(f"file {path}: unsupported file type (use .uff, .unv or .csv)")


# ----------------------------------------------------------------- campaigns
@dataclass(frozen=True)
class Run:
    """One run of a campaign: a channel of a file at a taxi speed.

    Attributes
    ----------
    file : str
        Path of the data file.
    channel : str
        Channel name in it.
    speed_m_s : float
        Taxi speed [m/s].
    notes : str
    test : {"taxi", "impact"}
        Steady running (the default) or a free decay after an impact (used
        for modal identification).
    quantity : str or None
        Measured quantity assumed for records that declare none.
    """

    file: str
    channel: str
    speed_m_s: float
    notes: str = ""
    test: str = "taxi"
    quantity: str | None = None

    def load(self) -> Channel:
        """The run's channel (SI units).

        Returns
        -------
        Channel
        """
        return read_channels(self.file, assume_quantity=self.quantity).channel(self.channel)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return {"file": self.file, "channel": self.channel, "speed_m_s": self.speed_m_s,
                "notes": self.notes, "test": self.test, "quantity": self.quantity}


@dataclass(frozen=True)
class Campaign:
    """The runs of a campaign manifest, ordered by speed (iterable like a list of Run).

    Attributes
    ----------
    path : str
        The manifest.
    runs : tuple of Run
    """

    path: str
    runs: tuple[Run, ...] = field(default_factory=tuple)

    def __iter__(self):
        return iter(self.runs)

    def __len__(self) -> int:
        return len(self.runs)

    def __getitem__(self, i):
        return self.runs[i]

    @property
    def taxi(self) -> list[Run]:
        """The taxi (steady running) runs."""
        return [r for r in self.runs if r.test == "taxi"]

    @property
    def impact(self) -> list[Run]:
        """The impact (free decay) runs."""
        return [r for r in self.runs if r.test == "impact"]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``path`` and ``runs``."""
        return {"path": self.path, "runs": [r.to_dict() for r in self.runs]}

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per run: ``file``, ``channel``,
        ``speed_m_s`` [m/s], ``notes``, ``test``, ``quantity``; ``attrs["units"]`` maps
        every column to its unit (docs/conventions.md)."""
        import pandas as pd

        frame = pd.DataFrame([r.to_dict() for r in self.runs],
                             columns=["file", "channel", "speed_m_s", "notes", "test",
                                      "quantity"])
        return unit_frame(frame, {"file": "", "channel": "", "speed_m_s": "m/s", "notes": "",
                                  "test": "", "quantity": ""})


def read_manifest(path: str) -> Campaign:
    """Runs of a campaign manifest (TOML), ordered by speed.

    Parameters
    ----------
    path : str
        The manifest; data file paths in it are relative to its folder.

    Returns
    -------
    Campaign

    Raises
    ------
    InputError
        Malformed TOML, no runs, a missing or unknown key (with the nearest
        known one), a bad speed, test or quantity, a missing data file, or two
        taxi runs at one speed (both runs named).
    """
    p = _source_file(path)
    try:
        data = tomllib.loads(p.read_text("utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"file {path}: malformed TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"file {path}: cannot read file ({exc.__class__.__name__})") from None
    runs = data.get("run")
    if not isinstance(runs, list) or not runs:
        raise InputError(f"file {path}: no [[run]] entries")
    base = p.parent
    out = []
    taxi_at: dict[float, int] = {}
    for i, r in enumerate(runs, start=1):
        where = f"file {path}: run {i}"
        if not isinstance(r, dict):
            raise InputError(f"{where}: must be a table")
        unknown = next((k for k in r if k not in RUN_KEYS), None)
        if unknown is not None:
            raise InputError(f"{where}: unknown key '{unknown}'{suggest(unknown, RUN_KEYS)} "
                             f"(keys: {', '.join(RUN_KEYS)})")
        for key in ("file", "channel", "speed_m_s"):
            if key not in r:
                raise InputError(f"{where}: missing '{key}'")
        speed = r["speed_m_s"]
        if isinstance(speed, bool) or not isinstance(speed, int | float) or \
                not math.isfinite(speed) or speed < 0:
            raise InputError(f"{where}: speed_m_s must be a speed >= 0 (got {speed!r})")
        file = base / str(r["file"])
        if not file.exists():
            raise InputError(f"{where}: file {file} does not exist")
        if not file.is_file() or not os.access(file, os.R_OK):
            raise InputError(f"{where}: file {file} is not a readable regular file")
        test = str(r.get("test", "taxi"))
        if test not in ("taxi", "impact"):
            raise InputError(f"{where}: test = {test!r}: use taxi or impact")
        quantity = r.get("quantity")
        if quantity is not None and quantity not in QUANTITIES:
            raise InputError(f"{where}: quantity = {quantity!r}: use displacement, velocity or "
                             "acceleration")
        if test == "taxi":
            if float(speed) in taxi_at:
                raise InputError(f"file {path}: runs {taxi_at[float(speed)]} and {i} are both "
                                 f"taxi runs at speed_m_s = {speed:g}: one taxi run per speed "
                                 "(the summary has one row and one figure per speed; only "
                                 "impact runs may repeat a speed)")
            taxi_at[float(speed)] = i
        out.append(Run(str(file), str(r["channel"]), float(speed), str(r.get("notes", "")),
                       test, quantity))
    return Campaign(str(path), tuple(sorted(out, key=lambda r: r.speed_m_s)))
