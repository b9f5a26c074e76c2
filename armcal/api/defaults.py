"""The workflow's default figures, in a module that imports almost nothing: the command line's
parsers print them in ``--help`` without loading the workflow (``bench/startup.py``)."""

# Encoders with no good sample this long after the open never answered (s), and a capture with
# no good sample this long later on gives them up (s): the reader's own.
from armcal.acquisition.reader import DEFAULT_ANSWER_TIMEOUT_S as DEFAULT_ANSWER_TIMEOUT_S
from armcal.acquisition.reader import DEFAULT_GIVE_UP_S as DEFAULT_GIVE_UP_S

#: A target asked for without a value (um, 2 sigma).
DEFAULT_TARGET_UM = 8.0
#: With a target and no ``max_poses``, the ceiling is this many times the least poses.
DEFAULT_CEILING_FACTOR = 4
#: Default maximum permissible errors (mm): a few times the simulated arm's seat noise.
TOL_POINT_MM = 0.025
TOL_LENGTH_MM = 0.025
