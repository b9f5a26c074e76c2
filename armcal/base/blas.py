"""One BLAS thread: set by each entry point (command line, TUI, benches, the simulator, and a
script using :mod:`armcal.api` through :func:`armcal.api.limit_blas_threads`), never on import.

armcal's matrices are small (hundreds by tens): a multi-threaded BLAS only adds thread hand-off
and, on a busy 2-core machine, spin-waiting that once made an SVD 100 times slower.
"""

from __future__ import annotations

import os

_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads(threads: int = 1) -> None:
    """Use ``threads`` BLAS threads from now on, unless the user chose their own.

    The environment variables reach BLAS libraries loaded later (numpy, scipy's own); libraries
    already loaded are limited through threadpoolctl. A user's ``OPENBLAS_NUM_THREADS`` (or
    ``OMP_``/``MKL_``) set before the start wins.
    """
    if any(name in os.environ for name in _VARIABLES):
        return
    for name in _VARIABLES:
        os.environ[name] = str(threads)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=threads, user_api="blas")
