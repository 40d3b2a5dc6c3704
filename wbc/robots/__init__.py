"""Robot descriptions shipped with :mod:`wbc`."""

from wbc.robots.fr3 import fr3
from wbc.robots.panda import EE_FRAME, PANDA_HOME, PANDA_JOINTS, panda, panda_spec

__all__ = ["EE_FRAME", "PANDA_HOME", "PANDA_JOINTS", "fr3", "panda", "panda_spec"]
