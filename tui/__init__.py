"""The technician's Textual app: live encoders, pose capture and identification (``armcal tui``).

It adds display and keys only: the capture is :mod:`acquisition`'s runner and the
identification :func:`armcal.calib.identify.identify`, exactly as ``armcal acquire`` and
``armcal calibrate`` run them headless.
"""
