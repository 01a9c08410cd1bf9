"""The virtual test rig: the flywheel test bench of the paper's section 4.

The test gear (by default ``xiao2025-table2``) rolls on a flywheel at the
paper's taxi speeds. The flywheel's run-out and unevenness move the contact
surface sideways periodically at the rotation frequency ``f_rot = V / (2 pi
R_f)`` and its harmonics::

    y_g(t) = sum_k (runout / k) sin(2 pi k f_rot t + phi_k),   k = 1..harmonics

(phases ``phi_k`` drawn once from the seed), which enters the tire kinematics
as the runway input. A laser vibrometer measures the lateral velocity of the
strut's lower end (``y_dot``) with white measurement noise of standard
deviation ``noise`` [m/s]. The first ``settle`` seconds (the start transient)
are discarded. Every run is written as a UFF 58b file and a CSV file, with a
campaign manifest that :func:`shimmylab.testbench.files.read_manifest` reads.

The campaign folder is written whole or not at all: every option is checked
before any simulation, the files are written into a temporary sibling folder,
and that folder is renamed into place at the end (replacing an empty folder
or an earlier rig campaign; any other existing folder is refused).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.linear.stability import MAX_SPEED
from shimmylab.models import Gear
from shimmylab.nonlinear.simulation import MAX_ROWS, divergence_limits, simulate
from shimmylab.results import jsonable, unit_frame
from shimmylab.testbench._checks import OptionError, esc, integer, number
from shimmylab.testbench.files import MIN_SAMPLES, Channel, write_csv, write_uff

__all__ = ["Flywheel", "RigRun", "RigCampaign", "rig_campaign", "PAPER_SPEEDS"]

PAPER_SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
_HEADER = "# Virtual flywheel test campaign written by shimmylab rig simulate"


@dataclass(frozen=True)
class Flywheel:
    """Lateral run-out of the flywheel surface under the tire.

    Attributes
    ----------
    radius : float
        Flywheel radius [m].
    runout : float
        Lateral run-out of the first harmonic [m].
    harmonics : int
    phases : tuple of float
        Phase of each harmonic [rad].
    """

    radius: float
    runout: float
    harmonics: int
    phases: tuple[float, ...]

    def velocity(self, t, speed):
        """Lateral velocity of the surface under the tire [m/s].

        Parameters
        ----------
        t : float or ndarray
            Time [s].
        speed : float
            Rim speed (taxi speed) [m/s].

        Returns
        -------
        float or ndarray
        """
        w = np.asarray(speed) / self.radius  # rotation rate [rad/s]
        return sum(self.runout / k * k * w * np.cos(k * w * t + self.phases[k - 1])
                   for k in range(1, self.harmonics + 1))


@dataclass(frozen=True)
class RigRun:
    """One file of a rig campaign.

    Attributes
    ----------
    speed_m_s : float
        Taxi speed [m/s].
    file : str
        UFF file, relative to the campaign folder (a CSV copy beside taxi runs).
    test : {"taxi", "impact"}
    rotation_hz : float
        Flywheel rotation frequency [Hz].
    """

    speed_m_s: float
    file: str
    test: str
    rotation_hz: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return jsonable(asdict(self))


@dataclass(frozen=True)
class RigCampaign:
    """A simulated campaign as written.

    Attributes
    ----------
    manifest : Path
        The campaign manifest ``campaign.toml``.
    folder : Path
        The campaign folder.
    runs : tuple of RigRun
    """

    manifest: Path
    folder: Path
    runs: tuple[RigRun, ...]

    def __fspath__(self) -> str:
        return str(self.manifest)

    def __str__(self) -> str:
        return str(self.manifest)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (paths as strings)."""
        return jsonable({"manifest": str(self.manifest), "folder": str(self.folder),
                         "runs": [r.to_dict() for r in self.runs]})

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per file: ``speed_m_s``, ``file``,
        ``test``, ``rotation_hz``; ``attrs["units"]`` maps every column to its unit
        (docs/conventions.md)."""
        import pandas as pd

        frame = pd.DataFrame([asdict(r) for r in self.runs],
                             columns=["speed_m_s", "file", "test", "rotation_hz"])
        return unit_frame(frame, {"speed_m_s": "m/s", "file": "", "test": "",
                                  "rotation_hz": "Hz"})


def _is_rig_folder(path: Path) -> bool:
    manifest = path / "campaign.toml"
    try:
        return manifest.is_file() and manifest.read_text("utf-8").startswith(_HEADER)
    except (OSError, UnicodeDecodeError):
        return False


def check_folder(folder: str | os.PathLike) -> Path:
    """The campaign folder ``folder`` if the rig may write it; refuse it otherwise.

    Parameters
    ----------
    folder : str or path
        Must not exist, or be an empty folder or an earlier rig campaign
        (replaced whole); its nearest existing parent must be a folder.

    Returns
    -------
    Path
    """
    out = Path(folder)
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise OptionError(f"{{folder}} {esc(out)}: exists and is not a folder", "folder")
        if any(out.iterdir()) and not _is_rig_folder(out):
            raise OptionError(f"{{folder}} {esc(out)}: exists, is not empty and is not a rig "
                              "campaign (choose a new folder)", "folder")
    for parent in out.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OptionError(f"{{folder}} {esc(out)}: {esc(parent)} is not a folder",
                                  "folder")
            break
    return out


@contextlib.contextmanager
def _staged(out: Path):
    """Yield a temporary sibling of ``out``; rename it into place on success."""
    created = []
    for parent in reversed(out.absolute().parents):
        if not parent.exists():
            parent.mkdir()
            created.append(parent)
    base = out.absolute().parent
    tag = f"{os.getpid()}.{secrets.token_hex(4)}"
    tmp = base / f".{out.name}.{tag}.part"
    tmp.mkdir()  # (not mkdtemp: the folder gets the usual permissions)
    try:
        yield tmp
        if out.exists() or out.is_symlink():
            old = base / f".{out.name}.{tag}.old"
            os.replace(out, old)
            try:
                os.replace(tmp, out)
            except OSError:
                os.replace(old, out)
                raise
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink()
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for parent in reversed(created):
            with contextlib.suppress(OSError):
                parent.rmdir()
        raise


def rig_campaign(gear: Gear, folder: str | os.PathLike, *, speeds: Sequence[float] = PAPER_SPEEDS,
                 duration: float = 4.0, settle: float = 1.0, fs: float = 2000.0,
                 noise: float = 1e-5, radius: float = 0.5, runout: float = 1e-4,
                 harmonics: int = 3, seed: int = 0, impact: float = 0.0,
                 progress: Callable[[str, int, int | None], None] | None = None) -> RigCampaign:
    """Simulate a flywheel test campaign and write it as vibrometer files.

    Parameters
    ----------
    gear : Gear
        The test gear; its model needs the strut lateral velocity ``y_dot``.
    folder : str or path
        Campaign folder (see :func:`check_folder`); written whole or not at all.
    speeds : sequence of float
        Taxi speeds [m/s], positive, finite, distinct (one file each).
    duration : float
        Recorded length of each run [s] (> 0, at least 8 samples).
    settle : float
        Start transient simulated and dropped before the record [s] (>= 0).
    fs : float
        Sampling rate [Hz] (> 0).
    noise : float
        Standard deviation of the vibrometer noise [m/s] (>= 0).
    radius : float
        Flywheel radius [m] (> 0).
    runout : float
        Lateral run-out of the first harmonic [m] (>= 0; 0: no excitation).
    harmonics : int
        Run-out harmonics (>= 1).
    seed : int
        Seed of the phases and the noise (>= 0).
    impact : float
        > 0 adds, at every speed, a free-decay run after an impact (an
        impulse giving the torsion rate this value [rad/s], no flywheel
        excitation), marked ``test = "impact"``; 0: none.
    progress : callable, optional
        ``progress(stage, done, total)`` after each simulated run.

    Returns
    -------
    RigCampaign
        Also usable as the manifest's path (``os.fspath``).
    """
    duration = number("duration", duration, positive=True)
    fs = number("fs", fs, positive=True)
    settle = number("settle", settle, minimum=0.0)
    noise = number("noise", noise, minimum=0.0)
    radius = number("radius", radius, positive=True)
    runout = number("runout", runout, minimum=0.0)
    harmonics = integer("harmonics", harmonics, minimum=1)
    seed = integer("seed", seed, minimum=0)
    impact = number("impact", impact, minimum=0.0)
    speeds = [number("speeds", v, positive=True) for v in speeds]
    for v in speeds:
        if v > MAX_SPEED:
            raise OptionError(f"{{speeds}}: {v:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                              "resolves (MAX_SPEED)", "speeds")
    if not speeds:
        raise OptionError("{speeds}: give at least one speed", "speeds")
    stems = [f"run-{v:g}ms" for v in speeds]
    for stem in stems:
        if stems.count(stem) > 1:
            same = ", ".join(f"{w!r}" for w, s in zip(speeds, stems, strict=True) if s == stem)
            raise OptionError(f"{{speeds}}: {same} m/s repeat one speed (file {stem}.uff)",
                              "speeds")
    samples = int(duration * fs)
    if samples < MIN_SAMPLES:
        raise OptionError(f"{{duration}} x {{fs}}: {samples} samples per run (at least "
                          f"{MIN_SAMPLES})", "duration", "fs")
    rows = int((settle + duration) * fs) + 1
    if rows > MAX_ROWS:
        raise OptionError(f"{{duration}} x {{fs}}: {rows} samples per run (limit {MAX_ROWS}); "
                          "shorten the run or lower the sampling rate", "duration", "fs")
    if gear.model.measured_state is None:
        raise InputError(f"rig: model {gear.model.name} declares no measured state")
    rate = next((n for n in gear.model.state_names if n.endswith("_dot") and n != "y_dot"), None)
    if impact > 0 and rate is None:
        raise OptionError(f"{{impact}}: model {esc(gear.model.name)} has no torsion rate state",
                          "impact")
    if impact > 0 and rate is not None:  # simulate refuses a start beyond the limits
        limit = float(divergence_limits(gear)[gear.model.state_names.index(rate)])
        if impact >= limit:
            raise OptionError(f"{{impact}}: {impact:g} is at or beyond the divergence limit of "
                              f"{rate} ({limit:g} in SI units), where a run stops at once; "
                              "lower {impact}", "impact")
    out = check_folder(folder)
    rng = np.random.default_rng(seed)
    k = gear.model.state_names.index(gear.model.measured_state)
    lines = [_HEADER,
             f'# gear: {gear.source}; flywheel radius {radius} m, run-out {runout} m, '
             f'{harmonics} harmonics; noise {noise} m/s; fs {fs} Hz', ""]
    runs: list[RigRun] = []
    total = len(speeds) * (2 if impact > 0 else 1)
    with _staged(out) as tmp:
        for speed, stem in zip(speeds, stems, strict=True):
            rot = speed / (2 * np.pi * radius)
            wheel = Flywheel(radius, runout, harmonics,
                             tuple(float(p) for p in rng.uniform(0, 2 * np.pi, harmonics)))
            r = simulate(gear, speed=float(speed), t_end=settle + duration, dt=1.0 / fs,
                         x0={}, runway=wheel)
            if r.diverged_at_s is not None:
                raise OptionError(f"{{speeds}}: the gear diverges at {speed:g} m/s (t = "
                                  f"{r.diverged_at_s:.3g} s); lower {{runout}}", "speeds",
                                  "runout")
            keep = r.t >= settle - 1e-12
            data = r.x[keep, k] + rng.normal(0.0, noise, int(keep.sum()))
            ch = Channel("strut_y", "velocity", 1.0 / fs, data)
            write_uff(str(tmp / f"{stem}.uff"), [ch])
            write_csv(str(tmp / f"{stem}.csv"), [ch])
            runs.append(RigRun(float(speed), f"{stem}.uff", "taxi", float(rot)))
            lines += ["[[run]]", f'file = "{stem}.uff"', 'channel = "strut_y"',
                      f"speed_m_s = {float(speed)!r}",
                      f'notes = "flywheel rotation {rot:.4g} Hz"', ""]
            if progress is not None:
                progress("simulating runs", len(runs), total)
            if impact > 0 and rate is not None:
                r = simulate(gear, speed=float(speed), t_end=duration, dt=1.0 / fs,
                             impulse={rate: impact})
                if r.diverged_at_s is not None:
                    raise OptionError(f"{{impact}}: the gear diverges after the impact at "
                                      f"{speed:g} m/s (t = {r.diverged_at_s:.3g} s); lower "
                                      "{impact}", "impact")
                data = r.x[:, k] + rng.normal(0.0, noise, r.t.size)
                ch = Channel("strut_y", "velocity", 1.0 / fs, data)
                write_uff(str(tmp / f"{stem}-impact.uff"), [ch])
                runs.append(RigRun(float(speed), f"{stem}-impact.uff", "impact", float(rot)))
                lines += ["[[run]]", f'file = "{stem}-impact.uff"', 'channel = "strut_y"',
                          f"speed_m_s = {float(speed)!r}", 'test = "impact"',
                          f'notes = "impact: {rate} += {impact} at t = 0"', ""]
                if progress is not None:
                    progress("simulating runs", len(runs), total)
        (tmp / "campaign.toml").write_text("\n".join(lines))
    return RigCampaign(out / "campaign.toml", out, tuple(runs))
