"""Walking's planning layer: gaits, footholds, swing trajectories, footsteps, the LIPM and the DCM.

Pure numpy: no simulator, no dynamics library, no controller. Every planner
returns references (positions, velocities, accelerations, contact
schedules, footholds) in the world frame, z up, for the QP controller to
turn into torques.
"""

from wbc.locomotion.bound_pitch import BoundPitchPlan, plan_bound_pitch, support_moment
from wbc.locomotion.capture import RecoveryStep, choose_recovery_step
from wbc.locomotion.contact_events import ContactEventDetector, ContactEvents, ContactSchedule, ContactState
from wbc.locomotion.crawl_sway import CrawlSway, SupportPhase, SwayPlan, inset_triangle, phase_margin, support_phases
from wbc.locomotion.dcm import DcmPlan, DcmReference
from wbc.locomotion.dcm_feedback import DcmFeedback
from wbc.locomotion.foothold import GRAVITY, RaibertFoothold
from wbc.locomotion.footstep_csv import footsteps_from_csv
from wbc.locomotion.footsteps import Footstep, Side, StepLimits, dcm_steps, plan_footsteps
from wbc.locomotion.gait import BIPED_FEET, QUADRUPED_FEET, Gait
from wbc.locomotion.gait_schedule import GaitSchedule
from wbc.locomotion.lipm import can_stop_without_step, capture_point, lip_solution, natural_frequency
from wbc.locomotion.support_polygon import SupportPolygon
from wbc.locomotion.swing import Quintic, SwingTrajectory

__all__ = [
    "BIPED_FEET",
    "BoundPitchPlan",
    "GRAVITY",
    "QUADRUPED_FEET",
    "ContactEventDetector",
    "ContactEvents",
    "ContactSchedule",
    "ContactState",
    "CrawlSway",
    "DcmFeedback",
    "DcmPlan",
    "DcmReference",
    "Footstep",
    "Gait",
    "GaitSchedule",
    "Quintic",
    "RaibertFoothold",
    "RecoveryStep",
    "Side",
    "SupportPhase",
    "StepLimits",
    "SupportPolygon",
    "SwayPlan",
    "SwingTrajectory",
    "can_stop_without_step",
    "capture_point",
    "choose_recovery_step",
    "dcm_steps",
    "footsteps_from_csv",
    "inset_triangle",
    "lip_solution",
    "natural_frequency",
    "phase_margin",
    "plan_bound_pitch",
    "plan_footsteps",
    "support_moment",
    "support_phases",
]
