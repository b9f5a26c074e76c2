"""The ISO 10360-12 reverification certificate: report.html (self-contained) and report.pdf
(WeasyPrint, the calibration certificate's print CSS: A4, the arm, serials, date and certificate
number on every page, "page N of M", SIMULATED on every page of a simulated run).

It shows each figure by its designation against its MPE, with its U (k = 2), the decision rule
and the decision, the reference sphere's and the length standard's identities and calibration
dates (an artefact past its date named), and a bar chart of each figure against its MPE.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Mapping
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from armcal.report.html import _STYLE, _e, _page_css, _pairs, _serials, _signatures, _table
from armcal.report.pdf import pdf_bytes


def figures_chart(figures: list[Mapping[str, Any]]) -> bytes:
    """PNG: each |figure| (bar, with its U) against its MPE (line) and, under a guard band,
    the acceptance limit."""
    fig, ax = plt.subplots(figsize=(7.0, 2.8))
    names = [f["name"] for f in figures]
    values = [abs(f["value_um"]) for f in figures]
    colours = ["#060" if f["passed"] else "#b00" for f in figures]
    ax.bar(names, values, yerr=[f["u_um"] for f in figures], color=colours, capsize=4)
    for i, f in enumerate(figures):
        ax.hlines(f["mpe_um"], i - 0.4, i + 0.4, colors="#222", linewidth=2)
        ax.text(i + 0.42, f["mpe_um"], f"MPE {f['mpe_um']:g}", va="center", fontsize=7)
        if f["limit_um"] != f["mpe_um"]:
            ax.hlines(f["limit_um"], i - 0.4, i + 0.4, colors="#888", linestyles="dashed")
    top = max(max(values), max(f["mpe_um"] for f in figures))
    ax.set_ylim(0, 1.25 * top)
    ax.set_ylabel("|figure| (\u00b5m)")
    ax.set_title("each figure (bar, U at k = 2) against its MPE (line)", fontsize=9)
    fig.subplots_adjust(left=0.1, right=0.9, bottom=0.12, top=0.88)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


def render(doc: Mapping[str, Any]) -> str:
    """The certificate page of a reverification's report document (its report.json plus a
    ``header``: arm, encoder_serials, certificate, date_utc, simulated, software_version,
    operator, temperature_c, parameter_file, verdict)."""
    parts = _opening(doc) + _particulars(doc) + _results(doc) + _artefacts(doc)
    parts += _procedure(doc) + _uncertainty()
    return "\n".join(parts)


def _opening(doc: Mapping[str, Any]) -> list[str]:
    """The page's head and title, SIMULATED first when the arm was."""
    h = doc["header"]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>armcal reverification certificate {_e(h['certificate'])}: {_e(h['arm'])}</title>",
        f"<style>{_STYLE}{_page_css(doc)}</style></head><body>",
    ]
    if h.get("simulated"):
        parts.append('<p class="simulated">SIMULATED: not a measurement of a real arm</p>')
    return [*parts, "<h1>Reverification certificate (ISO 10360-12)</h1>"]


def _particulars(doc: Mapping[str, Any]) -> list[str]:
    """What was verified, when and by whom; the decision and its rule."""
    h, spec = doc["header"], doc["specification"]
    return [
        _pairs(
            [
                ("Arm", h["arm"]),
                ("Encoder serials", _serials(h.get("encoder_serials"))),
                ("Parameter file", h.get("parameter_file") or "-"),
                ("Calibration record", h.get("calibration_record") or "-"),
                ("Date (UTC)", h["date_utc"]),
                ("Certificate", h["certificate"]),
                ("Operator", h.get("operator") or "-"),
                ("Temperature", f"{spec['temperature_c']:g} \u00b0C"),
            ]
        ),
        f'<p class="verdict {"pass" if doc["passed"] else "fail"}">{_e(h["verdict"])}</p>',
        f"<p><b>Decision rule.</b> {_e(h['decision_rule'])}</p>",
    ]


def _results(doc: Mapping[str, Any]) -> list[str]:
    """Each figure against its MPE, with its U and decision: a table and the chart."""
    rows = [
        (
            f["name"],
            f["designation"],
            f"{f['value_um']:+.2f} \u00b5m",
            f"{f['mpe_um']:g} \u00b5m",
            f"{f['u_um']:.2f} \u00b5m",
            f"{f['limit_um']:.2f} \u00b5m",
            "PASS" if f["passed"] else "FAIL",
        )
        for f in doc["figures"]
    ]
    chart = base64.b64encode(figures_chart(doc["figures"])).decode("ascii")
    return [
        "<h2>Results</h2>",
        _table(
            ["figure", "designation", "result", "MPE", "U (k = 2)", "accepted up to", "decision"],
            rows,
            left=2,
        ),
        f'<figure class="keep"><img alt="figures against their MPEs" '
        f'src="data:image/png;base64,{chart}"></figure>',
    ]


def _artefacts(doc: Mapping[str, Any]) -> list[str]:
    """The sphere, the length standard and the probe ball, then the warnings (an artefact
    past its calibration date)."""
    spec = doc["specification"]
    sphere, standard = spec["sphere"], spec["standard"]
    lengths = ", ".join(f"{k} {v:.4f} mm" for k, v in standard["lengths_mm"].items())
    parts = [
        "<h2>Artefacts</h2>",
        _table(
            ["artefact", "identity", "certified", "U (k = 2)", "calibrated"],
            [
                (
                    "reference sphere",
                    sphere["identity"] or "-",
                    f"diameter {sphere['diameter_mm']:.4f} mm, form {sphere['form_um']:g} \u00b5m",
                    f"{sphere['u_um']:g} \u00b5m",
                    sphere["calibrated"] or "-",
                ),
                (
                    "length standard",
                    standard["identity"] or "-",
                    f"{lengths} at 20 \u00b0C, {standard['expansion_per_k']:.3g} /K",
                    f"{standard['uncertainty_um']:g} \u00b5m",
                    standard["calibrated"] or "-",
                ),
                ("probe ball", "-", f"diameter {spec['probe_diameter_mm']:.4f} mm", "-", "-"),
            ],
            left=2,
        ),
    ]
    return parts + [f'<p class="warn">{_e(warning)}</p>' for warning in doc.get("warnings", [])]


def _procedure(doc: Mapping[str, Any]) -> list[str]:
    """How many points were probed, where, and how each was taken."""
    counts = doc["specification"]["counts"]
    return [
        "<h2>Procedure</h2>",
        f"<p>{counts['sphere_points']} points on the sphere at each of "
        f"{counts['sphere_positions']} positions (P_Size, P_Form: the worse position), "
        f"{counts['articulation_points']} points in each of {counts['articulations']} "
        f"articulations (L_Dia), the length standard at {counts['length_placements']} "
        f"placements x {counts['length_repetitions']} repetitions (E_Uni). "
        f"{len(doc['points'])} points probed, each taken when the probe was still; every one is "
        "in report.json.</p>",
    ]


def _uncertainty() -> list[str]:
    """What each U holds, then the signatures and the page's end."""
    return [
        "<h2>Uncertainty</h2>",
        "<p>Each U is an expanded uncertainty with coverage factor k = 2 and holds what the "
        "artefacts contribute: the sphere's calibrated diameter (P_Size), its calibrated form "
        "(P_Form, L_Dia), the standard's calibrated length and its temperature (E_Uni).</p>",
        _signatures(),
        "</body></html>\n",
    ]


def certificate_files(doc: Mapping[str, Any]) -> dict[str, bytes]:
    """report.html and report.pdf of the document."""
    page = render(doc)
    return {"report.html": page.encode(), "report.pdf": pdf_bytes(page)}
