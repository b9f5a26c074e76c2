"""The identification algorithms by name, in a module that imports nothing: ``armcal solve
--help`` lists them without loading scipy (:mod:`armcal.calib.identify` runs them)."""

ALGORITHMS = ("mcso+lm", "mcso", "cso", "lm")
