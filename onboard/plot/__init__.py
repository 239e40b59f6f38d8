"""Pictures of impacts (matplotlib is an optional extra: ``pip install 'soilprobe[plot]'``)."""

from onboard.plot.impact_figure import (
    INSTALL_HINT,
    PlotUnavailable,
    impact_figure,
    render_impact_png,
    report_lines,
)

__all__ = ["INSTALL_HINT", "PlotUnavailable", "impact_figure", "render_impact_png", "report_lines"]
