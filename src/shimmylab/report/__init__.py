"""The design-review report: one self-contained HTML file of every analysis of a gear.

>>> import shimmylab as sl
>>> from shimmylab.report import describe_gear
>>> rows = {p.name: p for p in describe_gear(sl.load(Csh=80.0)).parameters}
>>> rows["Csh"].value, rows["Csh"].unit, rows["Csh"].provenance
(80.0, 'N m s/rad', 'set')

:func:`build_report` runs the analyses (a typed :class:`Report`),
:func:`render_html` writes the page (Jinja2 templates, figures embedded, print
styles); ``shimmylab report SOURCE --out report.html`` does both. The gear
helpers (:func:`describe_gear`, :func:`command`, :func:`gear_toml`) serve the
explorer too. This layer sits above the facade and the figures.
"""

from shimmylab.report.build import (
    EmbeddedFigure,
    MapSummary,
    Report,
    ReportSettings,
    TimeHistory,
    build_report,
)
from shimmylab.report.gear import (
    ConsistencyRow,
    DerivedRow,
    GearDescription,
    ParameterRow,
    command,
    describe_gear,
    gear_toml,
    number_text,
    source_arguments,
)
from shimmylab.report.html import render_html

__all__ = ["build_report", "render_html", "Report", "ReportSettings", "EmbeddedFigure",
           "TimeHistory", "MapSummary", "describe_gear", "GearDescription", "ParameterRow",
           "DerivedRow", "ConsistencyRow", "command", "source_arguments", "gear_toml",
           "number_text"]
