"""Closed-form control laws: the baselines every QP task is checked against."""

from wbc.baselines.contact_inverse_dynamics import ContactInverseDynamics
from wbc.baselines.hybrid import ClosedFormHybrid
from wbc.baselines.jt_impedance import JTImpedance
from wbc.baselines.mink_ik import MinkIKPD
from wbc.baselines.osc import ClosedFormOSC

__all__ = ["ClosedFormHybrid", "ClosedFormOSC", "ContactInverseDynamics", "JTImpedance"]
__all__ += ["MinkIKPD"]
