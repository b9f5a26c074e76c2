"""Kinematics, objective, optimisers, identifiability and parameter files. No I/O to devices.

The matrices here are small (hundreds by tens): a multi-threaded BLAS only adds thread hand-off
and, on a busy 2-core machine, spin-waiting that made an SVD 100 times slower. One BLAS thread
is the default unless the user set their own before numpy was imported.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
