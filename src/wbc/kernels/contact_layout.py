"""The layout of the compiled contact step's tables, its codes and its tolerances (:mod:`wbc.kernels.contact`)."""

#: Codes of :func:`contact_step`. INVALID: ``q`` or ``v`` is not finite, or the base quaternion is not of unit
#: norm (to :data:`QUATERNION_TOLERANCE`): the controller's checks then name the problem.
CLOSED_FORM, SOLVE, REFERENCE, INVALID = 0, 1, 2, 3
#: Largest departure of the base quaternion's norm from 1 (as ``wbc.Robot.base_rotation``).
QUATERNION_TOLERANCE = 1e-6

#: The tasks' kinds and the layout of every task's and contact's parameters: :mod:`wbc.spec` (``COM`` ...,
#: ``COM_*``, ``FRAME_*``, ``CONTACT_*``, ``ROBOT_*``), where the tasks and contacts that write them find them too.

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

