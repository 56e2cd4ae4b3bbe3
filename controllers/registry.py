"""Every built-in Block by kind and name (what `mocosim list` prints)."""
from __future__ import annotations

from .computed_torque import ComputedTorque
from .pd import PDGravity
from .plant import RigidPlant
from .trajectories import Constant, Quintic, Sines

LAWS = {cls.name: cls for cls in (PDGravity, ComputedTorque)}
TRAJECTORIES = {cls.name: cls for cls in (Constant, Quintic, Sines)}
PLANTS = {cls.name: cls for cls in (RigidPlant,)}
KINDS = {"law": LAWS, "trajectory": TRAJECTORIES, "plant": PLANTS}


def block_class(kind: str, name: str):
    """The Block class of a kind ('law', 'trajectory', 'plant') and name."""
    return KINDS[kind][name]
