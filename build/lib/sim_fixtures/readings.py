"""What a simulated absolute encoder reads: sensor angles to counts."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def degrees_to_counts(angles_deg: np.ndarray, counts_per_rev: Sequence[int]) -> list[int]:
    """Single-turn absolute positions (counts in 0..cpr-1) at these sensor angles (deg)."""
    cpr = np.asarray(counts_per_rev, dtype=np.int64)
    return [int(c) for c in np.rint(np.asarray(angles_deg) / 360.0 * cpr).astype(np.int64) % cpr]
