"""A foot's contact switched from its measured state: one set of parts for every walking robot.

The walkers (:mod:`wbc.walker` for the Go2, :mod:`wbc.biped_walker` for the G1)
advance a :class:`~wbc.locomotion.ContactEventDetector` each step and hand
each foot's state to :func:`switch_contact`, which drives the foot's contact
on the stack:

* ``STANCE``: the contact is on (anchored where the foot is when switched
  on); after a touchdown its normal force is bounded by ``scale * weight``
  while the detector's scale ramps up to 1, then unbounded.
* ``LIFTING``: the bound starts at the force the foot carried when the ramp
  began and follows the detector's scale down to 0.
* then one step at a zero bound (``RELEASING``): the QP plans no force on the
  foot before the contact leaves it, so its force never steps;
* then the contact leaves the QP (``LIFTED``, the step to plan the swing),
  and the foot swings (``SWINGING``).
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING

from wbc.locomotion import ContactState

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.contacts import Contact

__all__ = ["Switch", "switch_contact"]


class Switch(enum.Enum):
    """What :func:`switch_contact` did to a foot's contact this step."""

    STANCE = "stance"
    LIFTING = "lifting"
    RELEASING = "releasing"
    LIFTED = "lifted"
    SWINGING = "swinging"


def switch_contact(contact: Contact, state: ContactState, before: ContactState, scale: float,
                   carried: Callable[[], float], weight: float) -> Switch:
    """Drive ``contact`` for one step from the foot's detected ``state`` (``before``: the last step's).

    Args:
        contact: The foot's contact, on the controller's stack.
        state: The detector's state of the foot at this step.
        before: Its state at the step before.
        scale: The detector's force scale in [0, 1] (the ramp).
        carried: The normal force the foot carries now [N], asked for only when a lift-off ramp begins
            (the controller's last contact forces are made on demand).
        weight: The bound's scale after a touchdown [N] (the robot's weight).

    Returns:
        What was done; ``LIFTED`` on the step the contact left the QP.
    """
    if state is ContactState.STANCE:
        if not contact.active:
            contact.activate()
        bound = None if scale >= 1.0 else weight
        scale = min(scale, 1.0)
        if contact.max_normal_force != bound:
            contact.set_max_normal_force(bound)
        if contact.force_scale != scale:
            contact.set_force_scale(scale)
        return Switch.STANCE
    if state is ContactState.LIFTING:
        if before is not ContactState.LIFTING:
            contact.set_max_normal_force(max(carried(), 1.0))
        contact.set_force_scale(scale)
        return Switch.LIFTING
    if contact.active and before is ContactState.LIFTING:  # one step at a zero bound, then off
        contact.set_force_scale(0.0)
        return Switch.RELEASING
    if contact.active:
        contact.deactivate()
        contact.set_max_normal_force(None)
        contact.set_force_scale(1.0)
        return Switch.LIFTED
    return Switch.SWINGING
