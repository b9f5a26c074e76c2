"""The Python API example in docs/api.md runs as written and leaves what it says."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal.calib.paramfile import read_parameter_file
from armcal.records import Records

API_MD = Path(__file__).parent.parent / "docs" / "api.md"


@pytest.mark.usefixtures("light_report")  # three reports: their contents are test_report's
def test_the_documented_example_runs(tmp_path, monkeypatch, capsys, records_db):
    """Calibrate, verify, solve, list and compare through armcal.api alone, as documented."""
    (example,) = re.findall(r"```python\n(.*?)```", API_MD.read_text(), re.S)
    assert "import armcal." not in example and "from armcal." not in example
    monkeypatch.chdir(tmp_path)
    exec(compile(example, str(API_MD), "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith(("PASS - held-out largest deviation ", "FAIL - "))
    first_folder = (tmp_path / "params.reports").glob("*-calibration")
    (folder,) = first_folder  # one calibration of params.toml: its report folder
    assert printed[1] == f"30 poses; {folder / 'report.html'}"
    assert re.fullmatch(r"predicted worst point error \d+\.\d um", printed[2])
    assert printed[3] == "verification passed"
    assert printed[4] == "['calibration', 'verification', 'calibration']"
    assert printed[5].startswith("no change beyond the uncertainties since "), printed[5]
    assert read_parameter_file(tmp_path / "params.toml").identification["pose_count"] == 30
    report = json.loads((tmp_path / "params.report" / "report.json").read_text())
    assert report["header"]["operator"] == "example script"
    assert report["files"]["journal"] == str(tmp_path / "params.journal.json")
    with Records(records_db) as records:
        first, verification, second = records.list()
    assert first.journal_sha256 is not None
    assert first.files["parameter_file"] == str(tmp_path / "params.toml")
    assert first.files["report"] == str(folder)
    assert first.encoder_serials is not None and verification.kind == "verification"
    assert verification.verified_record == first.id
    assert second.files["parameter_file"] == str(tmp_path / "again.toml")
