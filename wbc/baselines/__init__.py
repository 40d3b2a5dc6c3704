"""Closed-form control laws: the baselines every QP task is checked against."""

from wbc.baselines.hybrid import ClosedFormHybrid
from wbc.baselines.jt_impedance import JTImpedance
from wbc.baselines.mink_ik import MinkIKPD
from wbc.baselines.osc import ClosedFormOSC

__all__ = ["ClosedFormHybrid", "ClosedFormOSC", "JTImpedance"]
__all__ += ["MinkIKPD"]
