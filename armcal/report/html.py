"""report.html: the calibration certificate as one self-contained page (plots embedded as base64
data URIs, no outside links), so it opens offline and survives being mailed on its own; its print
CSS (A4, the arm, serials, date and certificate number on every page, "page N of M", SIMULATED
on every page of a simulated run) is what :mod:`armcal.report.pdf` renders to report.pdf.

Every number is shown with its unit and a sensible number of digits, every figure by its name
in words: no raw keys.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence
from typing import Any

from armcal.base.escaping import css_string
from armcal.report.plots import Plot

#: The coverage factor of every expanded uncertainty the certificate states.
COVERAGE_K = 2

DECISION_RULE = (
    "Simple acceptance (ISO 14253-5 / ASME B89.7.3.1, guard band zero): a figure conforms when "
    "its measured value does not exceed its maximum permissible error; the measurement "
    "uncertainty is stated, not subtracted from or added to the tolerance."
)
CALIBRATION_RULE = (
    "A calibration states the identified parameters and the figures below; it is accepted when "
    "the parameters, fitted without them, also fit the held-out poses. Conformity with "
    "tolerances is declared by a verification (armcal verify) at seats the fit did not use, "
    "by this rule: " + DECISION_RULE
)

_STYLE = """
body { font-family: 'DejaVu Sans', sans-serif; margin: 2em; max-width: 60em; color: #222;
       font-size: 10.5pt; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.2em; margin-top: 1.2em; }
table { border-collapse: collapse; margin: 0.4em 0 1em; }
td, th { border: 1px solid #bbb; padding: 0.15em 0.5em; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
.verdict { font-size: 1.15em; font-weight: bold; } .warn { color: #b00; font-weight: bold; }
.fail { color: #b00; font-weight: bold; } .pass { color: #060; }
.simulated { color: #b00; font-weight: bold; font-size: 1.3em; border: 2px solid #b00;
             padding: 0.2em 0.5em; display: inline-block; }
.signatures td { border: none; border-bottom: 1px solid #444; height: 2.2em; min-width: 11em;
                 text-align: left; }
.signatures th { background: none; border: none; text-align: left; }
.hash { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.8em; word-break: break-all; }
figure { margin: 0.5em 0; } img { max-width: 100%; }
@media print {
  body { margin: 0; max-width: none; font-size: 9.5pt; }
  h1, h2, h3 { break-after: avoid; }
  table, figure, .keep { break-inside: avoid; }
  .page-break { break-before: page; }
}
"""


def _page_css(doc: Mapping[str, Any]) -> str:
    """@page: A4, the running head (arm, serials, date, certificate number), page N of M and,
    for a simulated run, SIMULATED in every page's top margin."""
    h = doc["header"]
    head = f"{h['arm']}\nencoders: {_serials(h['encoder_serials'])}"
    right = f"certificate {h.get('certificate') or '-'}\n{h['date_utc']}"
    simulated = "SIMULATED" if h.get("simulated") else ""
    box = "font-family: 'DejaVu Sans', sans-serif; font-size: 7.5pt; color: #444;"
    return f"""
@page {{
  size: A4; margin: 22mm 16mm 20mm 16mm;
  @top-left {{ content: {css_string(head)}; {box} width: 45%; white-space: pre-wrap; }}
  @top-center {{ content: {css_string(simulated)}; {box} font-size: 12pt; font-weight: bold;
                 color: #b00; }}
  @top-right {{ content: {css_string(right)}; {box} width: 35%; white-space: pre; }}
  @bottom-left {{ content: {css_string(f"armcal {h['software_version']}")}; {box} }}
  @bottom-right {{ content: "page " counter(page) " of " counter(pages); {box} }}
}}
"""


def _e(value: object) -> str:
    return html.escape(str(value))


def _table(
    head: Sequence[str], rows: Sequence[Sequence[object]], left: int = 1, cls: str = ""
) -> str:
    """A table; the first ``left`` columns are left-aligned (names), the rest numbers."""

    def cell(tag: str, i: int, v: object) -> str:
        return f"<{tag}{' class=l' if i < left else ''}>{_e(v)}</{tag}>"

    out = [f"<table{f' class={cls}' if cls else ''}><tr>"]
    out += [cell("th", i, h) for i, h in enumerate(head)]
    out.append("</tr>")
    for row in rows:
        out.append("<tr>" + "".join(cell("td", i, v) for i, v in enumerate(row)) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _pairs(rows: Sequence[tuple[str, object]], cls: str = "") -> str:
    body = "".join(
        f'<tr><th class="l">{_e(k)}</th><td class="l{" " + cls if cls else ""}">{_e(v)}</td></tr>'
        for k, v in rows
    )
    return f"<table>{body}</table>"


def _num(value: float | None, unit: str, digits: int = 4) -> str:
    """``0.0123 mm``; ``-`` for a missing figure."""
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def _um(value_mm: float | None, digits: int = 1) -> str:
    """``12.3 µm`` from mm (a rounded -0 shown as 0)."""
    return "-" if value_mm is None else f"{round(value_mm * 1000, digits) + 0.0:.{digits}f} \u00b5m"


def _serials(serials: Sequence[int | None] | None) -> str:
    if serials is None:
        return "serials not read"
    return ", ".join("?" if s is None else str(s) for s in serials)


def _identity(doc: Mapping[str, Any]) -> str:
    h, files = doc["header"], doc.get("files") or {}
    temperature = h.get("temperature_c")
    rows: list[tuple[str, object]] = [
        ("certificate number", h.get("certificate") or "-"),
        ("arm (profile)", f"{h['arm']} ({h['profile']})"),
        ("encoder serial numbers", _serials(h["encoder_serials"])),
        ("date (UTC)", h["date_utc"]),
        ("operator", h["operator"] or "not named"),
        ("temperature", "not recorded" if temperature is None else f"{temperature:.1f} \u00b0C"),
        ("software", f"armcal {h['software_version']}"),
        ("pose data", "SIMULATED (armcal's simulator)" if h.get("simulated") else "captured"),
    ]
    if files.get("parameter_file"):
        verb = "verified" if doc["kind"] == "verification" else "written"
        rows.append((f"parameter file {verb}", files["parameter_file"]))
    table = _pairs(rows)
    hashes = [("pose data sha256", h["data_sha256"])]
    sha = files.get("parameter_file_sha256") or (doc.get("verification") or {}).get(
        "parameter_file_sha256"
    )
    if sha:
        hashes.append(("parameter file sha256", sha))
    return table + _pairs(hashes, cls="hash")


def _standards(doc: Mapping[str, Any]) -> str:
    standards = doc.get("length_standards") or []
    if not standards:
        return (
            "<h2>Length standard</h2><p>None: no bar of certified length was measured; the "
            "scale is held at nominal and no length is calibrated.</p>"
        )
    errors = (doc.get("identification") or {}).get("length_errors_mm") or {}
    rows = []
    for s in standards:
        u = s.get("uncertainty_um")
        row = [
            s["name"],
            s.get("identity") or "not stated",
            s.get("certificate") or "not stated",
            _num(s["certified_mm"], "mm", 4),
            "not stated" if u is None else f"{u:.1f} \u00b5m",
        ]
        if errors:
            before = errors.get("before", {}).get(s["name"])
            after = errors.get("after", {}).get(s["name"])
            row += [_um(before), _um(after, 2)]
        rows.append(row)
    head = ["bar (seats)", "identity", "certificate", "certified length", f"U (k = {COVERAGE_K})"]
    if errors:
        head += ["error, nominal", "error, calibrated"]
    return "<h2>Length standard</h2>" + _table(head, rows, left=3)


def _seats(doc: Mapping[str, Any]) -> str:
    rows = []
    for s in doc["seats"]:
        b, a = s["before"], s["after"]
        rows.append(
            (
                s["seat"],
                s["poses"],
                f"{_um(b['error']['mean'])} / {_um(a['error']['mean'])}",
                f"{_um(b['error']['max'])} / {_um(a['error']['max'])}",
                f"{_um(b['spat_2sigma_mm'])} / {_um(a['spat_2sigma_mm'])}",
            )
        )
    head = ("seat", "poses", "mean E", "largest E", "2 sigma")
    if doc["kind"] == "verification":
        note = "nominal / verified parameters, every verification pose"
    else:
        note = "nominal / identified parameters, every pose the fit used"
    return f"<h2>Single-point repeatability</h2><p>{note}</p>" + _table(head, rows)


def _parameters(doc: Mapping[str, Any]) -> str:
    rows = []
    for p in doc["parameters"]:
        unit, digits = p["unit"], 4 if p["unit"] == "mm" else 5
        rows.append(
            (
                p["name"],
                _num(p["nominal"], unit, digits),
                _num(p["identified"], unit, digits),
                f"{p['change']:+.{digits}f} {unit}",
                "held at nominal" if p["held"] else _num(p["std"], unit, digits + 1),
            )
        )
    head = ("parameter", "nominal", "identified", "change", "1 sigma")
    return "<h2>Parameters</h2>" + _table(head, rows)


def _accuracy(doc: Mapping[str, Any]) -> str:
    a = doc["accuracy"]
    n = len(a.get("points_mm") or [])
    parts = a.get("parts") or {}
    rows: list[tuple[str, object]] = [
        (f"point error, worst of {n} test points", _num(a["worst_point_um"], "\u00b5m", 1)),
        ("point error, median", _num(a["median_point_um"], "\u00b5m", 1)),
    ]
    rows += _part_rows("point error", parts.get("point"))
    if a.get("worst_f_um") is not None:
        rows.append(("F at a point, worst", _num(a["worst_f_um"], "\u00b5m", 1)))
        rows += _part_rows("F", parts.get("f"))
    if a.get("worst_length_um") is None:
        rows.append(("length error", "not calibrated: no length standard, the scale is held"))
    else:
        rows += [
            ("length error, worst bar", _num(a["worst_length_um"], "\u00b5m", 1)),
            ("length error, median", _num(a["median_length_um"], "\u00b5m", 1)),
        ]
        rows += _part_rows("length error", parts.get("length"))
    if a.get("volume_text"):
        rows.append(("test volume", a["volume_text"]))
    if a.get("method_version") is None or a.get("coverage") is None:
        return f"<h2>Predicted accuracy (2 sigma, k = {COVERAGE_K})</h2>" + _pairs(rows)
    rows.append(("prediction method", f"version {a['method_version']}"))
    title = f"Predicted accuracy (upper bounds, {100 * a['coverage']:g} % coverage)"
    return f"<h2>{title}</h2>" + _pairs(rows)


def _part_rows(what: str, part: Mapping[str, Any] | None) -> list[tuple[str, object]]:
    """The noise and bias parts of a figure's worst (each its own bound: they do not add)."""
    if not part:
        return []
    return [
        (f"{what}, worst: noise part", _num(part["worst_noise_um"], "\u00b5m", 1)),
        (f"{what}, worst: bias part (held parameters)", _num(part["worst_bias_um"], "\u00b5m", 1)),
    ]


def _identification(doc: Mapping[str, Any]) -> str:
    ident = doc["identification"]
    f = ident["objective_mm"]
    rows: list[tuple[str, object]] = [
        ("algorithm", ident["algorithm"]),
        ("poses", f"{ident['train_poses']} to fit, {ident['holdout_poses']} held out"),
        ("F, nominal parameters", _num(f.get("before_all"), "mm")),
        ("F, identified parameters", _num(f.get("written_all"), "mm")),
    ]
    holdout = f.get("after_holdout")
    if holdout is not None:
        rows.append(("F on the held-out poses", _num(holdout, "mm")))
    rows += [
        ("condition number", f"{ident['condition_number']:.0f}"),
        ("held at nominal", ", ".join(ident["held_fixed"]) or "none"),
        ("poses excluded", len(ident["screening"].get("excluded_poses", []))),
    ]
    return "<h2>Identification</h2>" + _pairs(rows)


def _verification(doc: Mapping[str, Any]) -> str:
    v = doc["verification"]
    rows = [
        (
            c["name"],
            f"{c['error_um']:.1f} \u00b5m",
            f"{c['limit_um']:.1f} \u00b5m",
            "pass" if c["passed"] else "FAIL",
        )
        for c in v["checks"]
    ]
    table = _table(("check", "measured", "maximum permissible error", "result"), rows)
    calibration = v.get("calibration_record")
    made_by = (
        f"<p>The verified parameter file was written by calibration record {calibration}.</p>"
        if calibration is not None
        else "<p>No recorded calibration wrote the verified parameter file.</p>"
    )
    return "<h2>Verification</h2>" + table + made_by


def _uncertainty(doc: Mapping[str, Any]) -> str:
    """The uncertainty statement, from the predicted accuracy, with its coverage factor."""
    k = COVERAGE_K
    standards = [s for s in doc.get("length_standards") or [] if s.get("uncertainty_um")]
    bar = "".join(
        f" The length standard {s['name']} is certified with U = {s['uncertainty_um']:.1f} \u00b5m"
        f" (k = {k})."
        for s in standards
    )
    a = doc.get("accuracy")
    if a:
        n = len(a.get("points_mm") or [])
        if a.get("coverage") is None:  # a record predicted before method version 2
            text = (
                f"The expanded uncertainty of a point measured with these parameters, from the "
                f"parameters' uncertainty alone, is U = {a['worst_point_um']:.1f} \u00b5m at the "
                f"worst of {n} workspace test points (median {a['median_point_um']:.1f} \u00b5m)"
            )
        else:
            parts = a.get("parts") or {}
            point = parts.get("point") or {}
            text = (
                f"The error a point measured with these parameters is predicted not to exceed, "
                f"at {100 * a['coverage']:g} % coverage, is U = {a['worst_point_um']:.1f} \u00b5m "
                f"at the worst of {n} test points over {a.get('volume_text', 'the reach')} "
                f"(median {a['median_point_um']:.1f} \u00b5m; noise part "
                f"{point.get('worst_noise_um', 0.0):.1f} \u00b5m, bias part of the parameters "
                f"the data could not identify {point.get('worst_bias_um', 0.0):.1f} \u00b5m)"
            )
        if a.get("worst_length_um") is not None:
            text += (
                f", and U = {a['worst_length_um']:.1f} \u00b5m for a length between two test "
                f"points (median {a['median_length_um']:.1f} \u00b5m)"
            )
        coverage = (
            f". U = k u with coverage factor k = {k}, about 95 % coverage for a normal distribution"
            if a.get("coverage") is None
            else ". These are upper bounds (armcal's prediction method version "
            f"{a['method_version']}), covering the parameters' noise and the manufacturing "
            "tolerance of the parameters held at nominal"
        )
        text += (
            coverage + ". It does not include the probing repeatability, the length "
            "standard's own uncertainty or thermal effects." + bar
        )
    else:
        text = (
            "The verification figures are measured values: the largest deviation of each seat "
            f"from its mean point, the spread as 2 sigma (k = {k}), and each bar's measured "
            "minus certified length." + bar
        )
    return f'<h2>Uncertainty statement</h2><p class="keep">{_e(text)}</p>'


def _signatures() -> str:
    rows = "".join(
        f"<tr><th>{role}</th><td>name</td><td>signature</td><td>date</td></tr>"
        for role in ("Operator", "Approved by")
    )
    return f'<h2>Signatures</h2><table class="signatures keep">{rows}</table>'


def _plot(plot: Plot) -> str:
    data = base64.b64encode(plot.png).decode("ascii")
    title = _e(plot.title)
    return (
        f'<figure><h3>{title}</h3><img alt="{title}" src="data:image/png;base64,{data}"></figure>'
    )


def title_of(doc: Mapping[str, Any]) -> str:
    """``Calibration certificate``, or ``Failed calibration report`` for a calibration that
    failed its tolerances (its verdict leads with the API's ``FAIL - ...``): a failed
    calibration certifies nothing."""
    kind = doc["kind"]
    if kind == "calibration" and doc["header"]["verdict"].startswith("FAIL"):
        return "Failed calibration report"
    return f"{kind.capitalize()} certificate"


def render(doc: Mapping[str, Any], plots: Sequence[Plot]) -> str:
    """The certificate: identity, verdict and decision rule, length standard, figures,
    uncertainty statement, signature lines, then the plots."""
    kind = doc["kind"]
    h = doc["header"]
    rule = DECISION_RULE if kind == "verification" else CALIBRATION_RULE
    title = title_of(doc)
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>armcal {_e(title.lower())} {_e(h.get('certificate') or '')}: {_e(h['arm'])}"
        "</title>",
        f"<style>{_STYLE}{_page_css(doc)}</style></head><body>",
    ]
    if h.get("simulated"):
        parts.append('<p class="simulated">SIMULATED: not a measurement of a real arm</p>')
    parts += [
        f"<h1>{_e(title)}</h1>",
        _identity(doc),
        f'<p class="verdict">{_e(h["verdict"])}</p>',
        f"<p><b>Decision rule.</b> {_e(rule)}</p>",
    ]
    change = doc.get("change")
    if change and change.get("changed"):
        parts.append(f'<p class="warn">{_e(change["message"])}</p>')
    parts.append(_standards(doc))
    if doc.get("verification"):
        parts.append(_verification(doc))
    if doc.get("identification"):
        parts.append(_identification(doc))
    if doc.get("accuracy"):
        parts.append(_accuracy(doc))
    parts.append(_uncertainty(doc))
    if doc.get("seats"):
        parts.append(_seats(doc))
    notes = (doc.get("identification") or {}).get("notes", [])
    if notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    parts.append(_signatures())
    if doc.get("parameters"):
        parts += ['<div class="page-break"></div>', _parameters(doc)]
    if plots:
        parts.append("<h2>Plots</h2>")
    parts += [_plot(p) for p in plots]
    parts.append("</body></html>\n")
    return "\n".join(parts)
