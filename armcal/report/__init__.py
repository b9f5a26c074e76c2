"""The calibration report a quality engineer files: report.json, PNG plots and report.html.

:mod:`armcal.report.content` gathers every figure into one JSON-ready document (pure, no
plotting), :mod:`armcal.report.plots` draws the PNGs with matplotlib's Agg backend,
:mod:`armcal.report.html` renders the self-contained HTML and :mod:`armcal.report.writer` writes
the folder atomically. The format is documented in ``docs/formats.md``.
"""
