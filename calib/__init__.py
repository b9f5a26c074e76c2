"""Kinematics, objective, optimisers, identifiability and parameter files. No I/O to devices.

BLAS threads are the entry points' business (:mod:`armcal.base.blas`), not an import's.
"""
