"""Every built-in Block by kind and name (what `mocosim list` prints)."""
from __future__ import annotations

from .adaptive import (AdaptiveComputedTorque, DesiredCompensationAdaptive, SlotineLiAdaptive,
                       SlotineLiAdaptiveKp)
from .computed_torque import (ComputedTorque, ComputedTorquePosition, ComputedTorquePredictive,
                              TaskComputedTorque, TaskPID)
from .lyapunov import WenLyapunov
from .passivity import PadenPanja, PadenPanjaFiltered, SlotineLi
from .pd import PDGravity
from .pid import JointPID
from .plant import RigidPlant
from .sensing import Differentiator
from .trajectories import Constant, Quintic, Sines, TaskQuintic

LAWS = {cls.name: cls for cls in (
    JointPID, PDGravity, TaskPID, ComputedTorque, ComputedTorquePosition, ComputedTorquePredictive,
    TaskComputedTorque, PadenPanja, PadenPanjaFiltered, SlotineLi, WenLyapunov,
    AdaptiveComputedTorque, SlotineLiAdaptive, SlotineLiAdaptiveKp, DesiredCompensationAdaptive)}
TRAJECTORIES = {cls.name: cls for cls in (Constant, Quintic, Sines, TaskQuintic)}
PLANTS = {cls.name: cls for cls in (RigidPlant,)}
FILTERS = {cls.name: cls for cls in (Differentiator,)}
KINDS = {"law": LAWS, "trajectory": TRAJECTORIES, "plant": PLANTS, "filter": FILTERS}


def block_class(kind: str, name: str):
    """The Block class of a kind ('law', 'trajectory', 'plant', 'filter') and name."""
    return KINDS[kind][name]
