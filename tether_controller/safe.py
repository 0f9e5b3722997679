"""The controller's answer to one state, fail-safe included (no ROS).

Shared by the controller node, the offline simulator and the bag replay, so all three
answer a bad state the same way: a state that is non-finite or implausible
(:func:`tether_sim.model.check_state`: |phi| at the 85 deg singular limit, l <= 0), or a
law that gives a non-finite tension, gets the fail-safe nominal tension T = -m u, which the
tension band always holds (``require_holds_nominal``). Any other answer is clamped to the
band, so no non-finite or out-of-limit command exists.
"""
from __future__ import annotations

from typing import NamedTuple, Optional, Sequence

from tether_controller.law import TensionLaw
from tether_sim.model import check_state


class Command(NamedTuple):
    tension: float  # T [N], finite and within the band
    clamped: bool  # the law asked for more than the band
    fail_safe: Optional[str]  # why the nominal tension was sent instead, or None


def safe_command(law: TensionLaw, state: Sequence[float]) -> Command:
    """``law.command(state)``, or the nominal tension with the reason."""
    try:
        check_state(state, 'state')
        tension, clamped = law.command(state)
    except ValueError as err:
        return Command(law.nominal_tension(), False, str(err))
    return Command(tension, clamped, None)
