"""The Python API example in docs/api.md runs as written and leaves what it says."""

from __future__ import annotations

import json
import re
from pathlib import Path

from encoder_helpers import no_leaks  # noqa: F401 - autouse

from armcal.calib.paramfile import read_parameter_file
from armcal.records import Records

API_MD = Path(__file__).parent.parent / "docs" / "api.md"


def test_the_documented_example_runs(tmp_path, monkeypatch, capsys, records_db):
    (example,) = re.findall(r"```python\n(.*?)```", API_MD.read_text(), re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(example, str(API_MD), "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("calibrated: F ")
    folder = (tmp_path / "params.report").resolve()  # the link to the latest report
    assert re.fullmatch(r"\d{8}T\d{6}Z-calibration", folder.name)
    assert printed[1] == f"30 poses; {folder / 'report.html'}"
    assert read_parameter_file(tmp_path / "params.toml").identification["pose_count"] == 30
    report = json.loads((tmp_path / "params.report" / "report.json").read_text())
    assert report["header"]["operator"] == "example script"
    assert report["files"]["journal"] == str(tmp_path / "session.json")
    with Records(records_db) as records:
        (record,) = records.list()
    assert record.journal_sha256 is not None
    assert record.files["parameter_file"] == str(tmp_path / "params.toml")
    assert record.files["report"] == str(folder)
