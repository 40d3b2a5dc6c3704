"""The G1's recovery policy: the standing robot's step recovery (``wbc balance --step-recovery``) and the walk's
mid-walk lateral catch (``wbc walk --robot g1``) share it (:class:`~wbc.locomotion.step_recovery.StepRecoveryPolicy`,
its sideways sequence :class:`~wbc.locomotion.lateral_recovery.LateralRecovery`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbc.biped_walker import COP_MARGIN_M
from wbc.locomotion import StepLimits
from wbc.locomotion.lateral_recovery import LateralRecovery
from wbc.locomotion.step_recovery import StepRecoveryPolicy

if TYPE_CHECKING:
    from wbc.biped_walker import BipedWalker

#: The recovery step's reach in the stance sole's frame: forward/back [m], and how much wider than the stance [m].
RECOVERY_STEP_LENGTH_M, RECOVERY_WIDENING_M = 0.45, 0.2
#: The weight's shift off the stepping sole and its swing [s]; the capture point's margin inside the soles [m].
SHIFT_S, SWING_S, MARGIN_M, OFFSET_M = 0.05, 0.25, 0.0, 0.03
#: How much lower the CoM is held once stepping [m].
CROUCH_M = 0.06
#: A recovery step this soon after the last one's touchdown is the other foot's [s] (see StepRecoveryPolicy).
ALTERNATE_S = 1.0
#: The sideways push's sequence (wbc.locomotion.lateral_recovery): the far sole in to this gap from the near one [m],
#: each step's swing [s], and how far beyond the soles' sides the CMP may go standing and over the steps [m].
LATERAL_GAP_M, LATERAL_SWING_S, HOLD_WIDTH_M, CMP_WIDTH_M = 0.08, 0.2, 0.04, 0.04


def recovery_policy(walker: BipedWalker, widening: float = RECOVERY_WIDENING_M, swing: float = SWING_S) -> StepRecoveryPolicy:
    """The G1's recovery policy for ``walker``, its step ``widening`` [m] wider than the stance at most and its
    ``swing`` [s], with the sideways sequence."""
    c = walker.contacts[0]
    w = walker.limits.foot_separation
    limits = StepLimits(foot_separation=w, max_step_length=RECOVERY_STEP_LENGTH_M, max_lateral_step=widening,
                        max_yaw_step=0.0, min_gap=walker.limits.min_gap)
    m = COP_MARGIN_M  # the soles as the DCM feedback's CoP clip sees them
    return StepRecoveryPolicy(walker.omega, limits, c.half_length - m, c.half_width - m, margin=MARGIN_M,
                              shift_time=SHIFT_S, swing_time=swing, offset=OFFSET_M,
                              landing_time=walker.ramp_time, crouch=CROUCH_M, alternate_within=ALTERNATE_S,
                              lateral=LateralRecovery(LATERAL_GAP_M, LATERAL_SWING_S, HOLD_WIDTH_M, CMP_WIDTH_M))
