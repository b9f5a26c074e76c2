"""Free space, checked before the work: a disk that cannot take a job's report or its record
was found only after the parameter file was written (exit 4), or after the whole capture.

The needs are generous margins over what a job writes (a report is under 1 MB; a record a few
KB, SQLite's journal and WAL beside it), so a check that passes leaves room for the job.
"""

from __future__ import annotations

import os
from pathlib import Path

from armcal.base.errors import OutputError

_MiB = 1024 * 1024
#: Free space a job's report folder needs (its plots, JSON, HTML and PDF: under 1 MB).
REPORT_BYTES = 16 * _MiB
#: Free space a record needs in a SQLite records database (with its journal and WAL).
RECORD_BYTES = 4 * _MiB


def check_free_space(path: str | Path, needed: int, what: str) -> None:
    """Refuse when the disk that would hold ``path`` (its nearest existing folder) has less
    than ``needed`` bytes free for this user.

    :raises OutputError: naming ``what``, the folder, what is free and what is needed.
    """
    folder = Path(os.path.abspath(path))
    while not folder.is_dir() and folder != folder.parent:
        folder = folder.parent
    try:
        st = os.statvfs(folder)
    except OSError:
        return  # not a disk that can say: the write will tell
    free = st.f_bavail * st.f_frsize
    if free < needed:
        raise OutputError(
            f"not enough free space for {what}: {free // 1024} KiB free on the disk of "
            f"{folder}, armcal needs {needed // _MiB} MiB (with a margin); free some space "
            "or write elsewhere"
        )
