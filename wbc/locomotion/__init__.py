"""Walking's planning layer: gaits, footholds, swing trajectories, footsteps, the LIPM and the DCM.

Pure numpy: no simulator, no dynamics library, no controller. Every planner
returns references (positions, velocities, accelerations, contact
schedules, footholds) in the world frame, z up, for the QP controller to
turn into torques.
"""

from wbc.locomotion.foothold import GRAVITY, RaibertFoothold
from wbc.locomotion.gait import BIPED_FEET, QUADRUPED_FEET, Gait
from wbc.locomotion.gait_schedule import GaitSchedule
from wbc.locomotion.swing import Quintic, SwingTrajectory

__all__ = ["BIPED_FEET", "GRAVITY", "QUADRUPED_FEET", "Gait", "GaitSchedule", "Quintic", "RaibertFoothold", "SwingTrajectory"]
