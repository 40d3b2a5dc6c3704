"""The layout of the compiled contact step's tables and parameters, its codes and its tolerances (:mod:`wbc.kernels.contact`)."""

#: Codes of :func:`contact_step`. INVALID: ``q`` or ``v`` is not finite, or the base quaternion is not of unit
#: norm (to :data:`QUATERNION_TOLERANCE`): the controller's checks then name the problem.
CLOSED_FORM, SOLVE, REFERENCE, INVALID = 0, 1, 2, 3
#: Largest departure of the base quaternion's norm from 1 (as ``wbc.Robot.base_rotation``).
QUATERNION_TOLERANCE = 1e-6

#: Task kinds (WHOLE_POSTURE: a posture whose rows cover the base too; MOMENTUM: the centroidal angular momentum).
COM, ORIENTATION, POSTURE, FRAME_POSITION, CONTACT_FORCE, WHOLE_POSTURE, MOMENTUM = 0, 1, 2, 3, 4, 5, 6
#: Parameters of each kind (POSTURE: 1 + 2 na + nq; WHOLE_POSTURE: 1 + 2 nv + nq).
COM_PARAMS, ORIENTATION_PARAMS, FRAME_PARAMS, FORCE_PARAMS, MOMENTUM_PARAMS = 23, 12, 20, 1, 7
#: Where a FRAME_POSITION task's numbers sit (weight at 0): stiffness (3), damping (3), target position (3), the
#: feed-forward velocity (3) and acceleration (3), the tracked point's offset in the frame (3), and whether it is
#: on (1.0; 0.0: an idle swing foot, zero rows). A FramePositionTask is one with no feed-forward, offset zero, on.
FRAME_STIFFNESS, FRAME_DAMPING, FRAME_TARGET, FRAME_VELOCITY, FRAME_ACCELERATION, FRAME_OFFSET, FRAME_ON = (
    1, 4, 7, 10, 13, 16, 19)
#: Where the CoM task's integrator (integral xyz, last time or NaN) sits in its row.
COM_INTEGRATOR = 19
#: Contact parameters before the inequality rows: kp, kd, offset, anchor position, anchor rotation, and the
#: normal-force row's upper bound (at :data:`CONTACT_UPPER`: the contact's ``normal_force_bound``, a ramp, else BIG).
CONTACT_FIXED = 18
CONTACT_UPPER = 17

#: Columns of ``sizes``.
S_NV, S_NA, S_NF, S_NX, S_NZ, S_ROWS, S_GLOBAL, S_HORIZON, S_NQ = 0, 1, 2, 3, 4, 5, 6, 7, 8
#: Columns of ``mode``.
M_RELAXED, M_ROWS_USED, M_TORQUE_OK = 0, 1, 2
#: Largest torque-limit overshoot accepted (as :data:`wbc.contact_qp.TORQUE_TOLERANCE`).
TORQUE_TOLERANCE = 1e-6

BIG = 1e10
#: Singular values below this share of the largest count as zero in a level's null space (as the numpy path).
NULL_RCOND = 1e-10
#: Largest relative residual of the contact dynamics (as :data:`wbc.contact_qp.DYNAMICS_TOLERANCE`).
DYNAMICS_TOLERANCE = 1e-6

