"""The exit statuses of every ``armcal`` command, in one place so scripts can rely on them.

0    done (a verification: passed)
1    a verification, or a calibration (solve, calibrate), failed its tolerances
2    bad input: an option, file or setting was refused; nothing was written (also: stdin
     ended while a manual seat change waited for Enter; the journal keeps the poses)
3    hardware never answered: no good sample from the encoders in the allowed time (also
     mid-run: 20 s without one; the journal keeps the poses)
4    the primary output (the parameter file; verify: the report) is written, but a secondary
     one (the report link, the record) failed after it; the message says which
141  stdout closed by its reader (``--events json | head -1``): the job stopped quietly, as a
     SIGPIPE would stop it; the journal keeps what was captured
129  hung up (SIGHUP: the terminal closed; armcal tui); the journal keeps what was captured
130  interrupted by Ctrl-C (SIGINT); the journal keeps what was captured
143  terminated by SIGTERM; the journal keeps what was captured; 128 + N for the other
     terminating signals (SIGHUP 129, SIGUSR1 138, SIGALRM 142: ``base/termination.py``)
"""

from __future__ import annotations

DONE = 0
VERIFICATION_FAILED = 1
CALIBRATION_FAILED = 1
BAD_INPUT = 2
NO_HARDWARE = 3
SECONDARY_OUTPUT_FAILED = 4
HUNG_UP = 129
INTERRUPTED = 130
STDOUT_CLOSED = 141
TERMINATED = 143
