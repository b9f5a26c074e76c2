"""report.html: one self-contained page (plots embedded as base64 data URIs, no outside links),
so it opens offline and survives being mailed on its own."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence
from typing import Any

from armcal.report.plots import Plot

_STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 60em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td, th { border: 1px solid #bbb; padding: 0.2em 0.6em; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
.verdict { font-size: 1.2em; font-weight: bold; } .warn { color: #b00; font-weight: bold; }
img { max-width: 100%; }
"""


def _e(value: object) -> str:
    return html.escape(str(value))


def _table(head: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    out = ["<table><tr>", *(f"<th>{_e(h)}</th>" for h in head), "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{_e(v)}</td>" for v in row) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _num(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _header(doc: Mapping[str, Any]) -> str:
    h = doc["header"]
    serials = h["encoder_serials"]
    known = "not read"
    if serials is not None:
        known = ", ".join("?" if s is None else str(s) for s in serials)
    rows = [
        ("arm", h["arm"]),
        ("profile", h["profile"]),
        ("encoder serial numbers", known),
        ("date (UTC)", h["date_utc"]),
        ("operator", h["operator"] or "-"),
        ("armcal", h["software_version"]),
        ("pose data sha256", h["data_sha256"]),
    ]
    body = "".join(
        f'<tr><th class="l">{_e(k)}</th><td class="l">{_e(v)}</td></tr>' for k, v in rows
    )
    return f"<table>{body}</table>"


def _seats(doc: Mapping[str, Any]) -> str:
    rows = []
    for s in doc["seats"]:
        b, a = s["before"], s["after"]
        rows.append(
            (
                s["seat"],
                s["poses"],
                f"{_num(b['error']['mean'])} / {_num(a['error']['mean'])}",
                f"{_num(b['error']['max'])} / {_num(a['error']['max'])}",
                f"{_num(b['objective_mm'])} / {_num(a['objective_mm'])}",
                f"{_num(b['spat_2sigma_mm'])} / {_num(a['spat_2sigma_mm'])}",
            )
        )
    head = ("seat", "poses", "mean E (mm)", "max E (mm)", "F (mm)", "2 sigma (mm)")
    return "<p>before / after, every pose the fit used</p>" + _table(head, rows)


def _parameters(doc: Mapping[str, Any]) -> str:
    rows = [
        (
            p["name"],
            p["unit"],
            _num(p["nominal"]),
            _num(p["identified"]),
            f"{p['change']:+.4f}",
            "held" if p["held"] else _num(p["std"], 5),
        )
        for p in doc["parameters"]
    ]
    return _table(("parameter", "unit", "nominal", "identified", "change", "1 sigma"), rows)


def _mapping(title: str, values: Mapping[str, Any]) -> str:
    rows = [(k, v) for k, v in values.items() if not isinstance(v, list | dict)]
    return f"<h2>{_e(title)}</h2>" + _table(("figure", "value"), rows)


def _plot(plot: Plot) -> str:
    data = base64.b64encode(plot.png).decode("ascii")
    return (
        f'<h3>{_e(plot.title)}</h3><img alt="{_e(plot.title)}" src="data:image/png;base64,{data}">'
    )


def render(doc: Mapping[str, Any], plots: Sequence[Plot]) -> str:
    """The page: header and verdict, change warning, figures, parameters, notes, plots."""
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>armcal {_e(doc['kind'])} report: {_e(doc['header']['arm'])}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>armcal {_e(doc['kind'])} report</h1>",
        _header(doc),
        f'<p class="verdict">{_e(doc["header"]["verdict"])}</p>',
    ]
    change = doc.get("change")
    if change and change.get("changed"):
        parts.append(f'<p class="warn">{_e(change["message"])}</p>')
    if doc.get("seats"):
        parts += ["<h2>Single-point repeatability</h2>", _seats(doc)]
    if doc.get("parameters"):
        parts += ["<h2>Parameters</h2>", _parameters(doc)]
    if doc.get("accuracy"):
        parts.append(_mapping("Predicted accuracy", doc["accuracy"]))
    if doc.get("verification"):
        parts.append(_mapping("Verification", doc["verification"]))
    notes = (doc.get("identification") or {}).get("notes", [])
    if notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    parts += [_plot(p) for p in plots]
    parts.append("</body></html>\n")
    return "\n".join(parts)
