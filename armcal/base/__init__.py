"""The base layer: errors, input-file rules, atomic outputs, locks and signals.

Every room of armcal (``calib``, ``drivers``, ``acquisition``, ``sim_fixtures``, ``tui``) and
every face (the API, the command line) imports from here; this package imports none of them.
"""
