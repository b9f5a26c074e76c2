"""report.pdf, the calibration certificate: A4, the running head and page numbering on every
page, the length standard, the uncertainty statement with k = 2, SIMULATED on every page of a
simulated run; and report.html, its source, with print CSS and no raw keys."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess

import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse


def _poppler(tool: str) -> str:
    found = shutil.which(tool)
    if found is None:
        pytest.skip(f"no {tool} (poppler-utils, which scripts/setup installs)")
    return found


@pytest.fixture(scope="module")
def certificate(simulated_calibration):
    """A simulated calibration's report folder (operator J. Tech)."""
    assert simulated_calibration.returncode == 0, simulated_calibration.stderr[-3000:]
    folder = (simulated_calibration.folder / "p.report").resolve()
    return folder, json.loads((folder / "report.json").read_text())


def _pages(pdf) -> list[str]:
    info = subprocess.run([_poppler("pdfinfo"), str(pdf)], capture_output=True, text=True)
    pages = int(re.search(r"^Pages:\s+(\d+)", info.stdout, re.M).group(1))
    assert re.search(r"^Page size:.*\(A4\)", info.stdout, re.M), info.stdout
    text = []
    for n in range(1, pages + 1):
        page = subprocess.run(
            [_poppler("pdftotext"), "-f", str(n), "-l", str(n), str(pdf), "-"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        text.append(" ".join(page.split()))  # one line: the running head may wrap
    return text


def test_the_pdf_is_an_a4_certificate_with_every_page_headed_and_numbered(certificate):
    folder, doc = certificate
    pages = _pages(folder / "report.pdf")
    h = doc["header"]
    assert len(pages) >= 2
    for n, page in enumerate(pages, start=1):
        assert f"page {n} of {len(pages)}" in page
        assert "SIMULATED" in page and h["arm"] in page
        assert h["certificate"] in page and h["date_utc"] in page
        assert ", ".join(str(s) for s in h["encoder_serials"]) in page
    whole = " ".join(pages)
    assert "Calibration certificate" in whole and h["verdict"] in whole
    assert "Decision rule" in whole
    assert "Length standard" in whole and "A-B" in whole and "300.0000 mm" in whole
    worst = doc["accuracy"]["worst_point_um"]
    assert f"U = {worst:.1f} µm" in whole and "k = 2" in whole
    assert "temperature not recorded" in whole and "operator J. Tech" in whole
    assert "Operator" in whole and "Approved by" in whole


def _visible(page: str) -> str:
    page = re.sub(r"<style>.*?</style>|<title>.*?</title>", "", page, flags=re.S)
    return html.unescape(re.sub(r"<[^>]+>", " ", re.sub(r'src="[^"]*"', "", page)))


def test_the_html_has_print_css_units_and_no_raw_keys(certificate):
    folder, _ = certificate
    page = (folder / "report.html").read_text()
    assert "@page" in page and "size: A4" in page and "counter(pages)" in page
    assert "@media print" in page and "break-inside: avoid" in page
    text = _visible(page)
    assert not re.search(r"\b[a-z]+_[a-z_]*(um|mm|held)\b", text)  # no worst_point_um, scale_held
    assert not re.search(r"\d\.\d{7,}", text)  # no full floats
    assert re.search(r"\d \u00b5m", text) and re.search(r"\d mm", text)
    assert "SIMULATED" in text


def test_the_length_standard_is_named_from_the_configurations_references(tmp_path, profile):
    from armcal import api
    from armcal.base.errors import ConfigError
    from armcal.calib.residuals import LengthReference
    from armcal.commands.output_options import references_from
    from armcal.sim_fixtures.arm import simulate_capture

    config = tmp_path / "arm.toml"
    config.write_text(
        '[encoders]\ntransport = "can"\n[references."A-B"]\nidentity = "ball bar BB-300 #4711"\n'
        'certificate = "DKD-K-12345 2026-03"\nuncertainty_um = 1.2\n'
    )
    references = references_from(str(config))
    standard = {"identity": "ball bar BB-300 #4711", "certificate": "DKD-K-12345 2026-03"}
    assert references == {"A-B": {**standard, "uncertainty_um": 1.2}}
    sim = simulate_capture(profile, seats=["A", "B"], n_per_seat=20, seed=2,
                           lengths_mm={("A", "B"): 300.0})  # fmt: skip
    bar = (LengthReference("A", "B", 300.0),)
    result = api.identify(sim.data, profile, lengths=bar, settings=api.IdentifySettings("lm"))
    outputs = api.Outputs(tmp_path / "p.toml", references=references, temperature_c=20.4)
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    api.finish(judged, sim.data, profile, api.check_outputs(outputs), lengths=bar)
    whole = " ".join(_pages(tmp_path / "p.report" / "report.pdf"))
    assert "ball bar BB-300 #4711" in whole and "DKD-K-12345 2026-03" in whole
    assert "1.2 µm" in whole and "temperature 20.4 °C" in whole and "SIMULATED" not in whole
    config.write_text('[references."A-B"]\nuncertainty = 1.2\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) uncertainty"):
        references_from(str(config))
