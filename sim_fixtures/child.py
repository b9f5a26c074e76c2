"""The simulated device's process: ``python -P -m armcal.sim_fixtures.child``.

Started by :class:`armcal.sim_fixtures.device.SimulatedDevice`: the first line on stdin is its
:class:`~armcal.sim_fixtures.device.SimulatorSettings` as JSON; the rest are the operator's
instructions. A settings line it cannot use ends it with status 2 and one line on stderr.
"""

from __future__ import annotations

import sys

from armcal.base.blas import limit_blas_threads
from armcal.base.errors import ArmcalError
from armcal.base.termination import handling_termination


def main() -> int:
    limit_blas_threads()
    from armcal.sim_fixtures.device import SimulatorSettings, serve

    line = sys.stdin.readline()
    try:
        settings = SimulatorSettings.from_json(line)
    except (ValueError, KeyError, TypeError) as err:
        print(f"simulated encoders: not a settings line ({err}): {line[:200]!r}", file=sys.stderr)
        return 2
    try:
        with handling_termination():
            return serve(settings, ready_json=True)
    except ArmcalError as err:
        print(f"simulated encoders: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
