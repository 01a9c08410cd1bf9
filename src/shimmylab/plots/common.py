"""Where a figure is drawn: the caller's Axes or Figure, or a new Figure.

Every figure function in :mod:`shimmylab.plots` takes ``ax=`` (an Axes, a
sequence of Axes for multi-panel figures, or a Figure to fill) and returns the
Figure it drew on. It writes no file: :func:`shimmylab._io.save_figure` (or
``fig.savefig``) does. New figures are :class:`matplotlib.figure.Figure`
objects not registered with pyplot, so a long-running process (the explorer)
holds no figures it has stopped using.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = ["panels", "wrap_title", "axis_label", "parameter_meaning", "SPEED_MEANING"]


def panels(ax: Any, nrows: int, *, figsize: tuple[float, float],
           sharex: bool = True) -> tuple[Figure, list[Axes]]:
    """The Figure and ``nrows`` stacked Axes to draw on.

    Parameters
    ----------
    ax : None, Axes, sequence of Axes, or Figure
        None: a new Figure of ``figsize``; a Figure: filled with new Axes;
        Axes: used as given (exactly ``nrows`` of them).
    nrows : int
        Panels, stacked vertically.
    figsize : (float, float)
        Size of a new Figure [inches].
    sharex : bool
        Panels of a new figure share the x axis.
    """
    if ax is None or isinstance(ax, Figure):
        fig = Figure(figsize=figsize) if ax is None else ax
        return fig, list(fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0])
    axes: list[Axes] = [ax] if isinstance(ax, Axes) else list(ax) \
        if isinstance(ax, Sequence | np.ndarray) else []
    if len(axes) != nrows or not all(isinstance(a, Axes) for a in axes):
        raise ValueError(f"ax: this figure needs {nrows} Axes (or a Figure, or None)")
    owner = axes[0].get_figure()
    assert isinstance(owner, Figure)
    return owner, axes


def wrap_title(text: str, width: int = 90) -> str:
    """``text`` broken into lines of at most ``width`` characters (titles are never cut).

    Parameters
    ----------
    text : str
        The title.
    width : int
        Largest number of characters on a line.
    """
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


#: what the speed axis ``V`` is when a figure names nothing else (a rig's "taxi speed" does)
SPEED_MEANING = "forward speed"


def axis_label(name: str, unit: str = "", meaning: str = "", *, scale: str = "linear") -> str:
    """The label of a parameter or speed axis, worded alike in every figure.

    ``"<meaning> <name> [<unit>]"``: ``"shimmy damper damping Csh [N m s/rad]"``,
    ``"forward speed V [m/s]"``. The meaning is what the model says the
    parameter is (its description, ``"Shimmy damper damping"``, its first
    letter lower-cased unless it starts an acronym) or a study axis's label that
    already ends in the symbol (``"shimmy damper damping Csh"``, ``"slenderness
    Lg/d"``: the symbol is not repeated). Without a meaning: ``V`` is the
    forward speed, any other name stands alone (``"Fz [N]"``).

    Parameters
    ----------
    name : str
        The symbol: the parameter's (or the axis's) name, ``"V"`` for the speed.
    unit : str
        Its SI unit; ``""``, ``"1"`` and ``"-"`` are shown as ``[-]``.
    meaning : str
        What it is, in words (a dataset coordinate's ``long_name``, a model's
        parameter description, a study axis label); ``""``: none.
    scale : {"linear", "log", "log10"}
        ``"log10"``: the axis shows log10 of the values (``"log10 of ..."``).

    Returns
    -------
    str
    """
    words = " ".join(str(meaning).split())
    if not words and name == "V":
        words = SPEED_MEANING
    if words == name:
        words = ""
    if len(words) > 1 and words[0].isupper() and not words[1].isupper():
        words = words[0].lower() + words[1:]  # "Strut height" -> "strut height"; "GH" stays
    # the symbol once: "strut height Lg", "slenderness Lg/d" already end in (or are) it
    named = bool(words) and (re.search(rf"(^|\s){re.escape(name)}(\s|$|\))", words) is not None)
    text = words if named else f"{words} {name}".strip()
    shown = "-" if unit in ("", "1", "-") else unit
    return f"log10 of {text} [{shown}]" if scale == "log10" else f"{text} [{shown}]"


def parameter_meaning(model: str, name: str) -> str:
    """What parameter ``name`` of the registered model ``model`` is (its description).

    ``""`` when the model is not known here or declares no such parameter (the
    label is then the symbol alone); ``V`` is :data:`SPEED_MEANING`.

    Parameters
    ----------
    model : str
        A model name (:data:`shimmylab.models.MODELS`).
    name : str
        A parameter name.
    """
    if name == "V":
        return SPEED_MEANING
    from shimmylab.models import MODELS

    params = MODELS[model].Parameters if model in MODELS else None
    return params.description(name) if params is not None and name in params.names() else ""
