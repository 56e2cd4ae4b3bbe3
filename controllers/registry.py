"""Every Block by kind and name (what `mocosim list` prints): the built-in ones, and the laws that
installed packages declare under the entry-point group `mocosim.laws` (name = the law's `name`,
value = 'module:Class' of a Law subclass). The installed laws are looked up only when a name is
not a built-in one or when the laws are listed, so a run of the built-in laws reads no package
metadata."""
from __future__ import annotations

from collections.abc import Iterator, Mapping
import importlib.metadata  # (entry_points read through the module: what is installed, at call time)

from .adaptive import (AdaptiveComputedTorque, DesiredCompensationAdaptive, SlotineLiAdaptive,
                       SlotineLiAdaptiveKp)
from .computed_torque import (ComputedTorque, ComputedTorquePosition, ComputedTorquePredictive,
                              TaskComputedTorque, TaskPID)
from .law import Law
from .lyapunov import WenLyapunov
from .passivity import PadenPanja, PadenPanjaFiltered, SlotineLi
from .pd import PDGravity
from .pid import JointPID
from .plant import RigidPlant
from .sensing import Differentiator
from .trajectories import Constant, Quintic, Sines, TaskQuintic

ENTRY_POINTS = "mocosim.laws"
BUILTIN_LAWS = {cls.name: cls for cls in (
    JointPID, PDGravity, TaskPID, ComputedTorque, ComputedTorquePosition, ComputedTorquePredictive,
    TaskComputedTorque, PadenPanja, PadenPanjaFiltered, SlotineLi, WenLyapunov,
    AdaptiveComputedTorque, SlotineLiAdaptive, SlotineLiAdaptiveKp, DesiredCompensationAdaptive)}


class _Laws(Mapping[str, type[Law]]):
    """The built-in laws, then (loaded once, on a miss or a listing) the installed packages'."""

    def __init__(self, builtin: Mapping[str, type[Law]]):
        self._laws = dict(builtin)
        self._loaded = False
        self.origin = {name: "mocosim" for name in builtin}  # law -> the distribution that provides it
        self.errors: list[str] = []  # installed laws that could not be taken, with why

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
            where = f"{ep.name} = {ep.value}" + (f" ({ep.dist.name})" if ep.dist is not None else "")
            try:
                cls = ep.load()
            except Exception as exc:  # another package's code: whatever it raises, it is not a law of ours
                self.errors.append(f"{where}: cannot be imported ({type(exc).__name__}: {str(exc)[:120]})")
                continue
            if not (isinstance(cls, type) and issubclass(cls, Law)):
                self.errors.append(f"{where}: not a subclass of mocosim.controllers.law.Law")
            elif cls.name != ep.name:
                self.errors.append(f"{where}: its class is named {cls.name!r}, not {ep.name!r}")
            elif ep.name in self._laws:
                self.errors.append(f"{where}: {ep.name!r} is already a law of {self.origin[ep.name]}")
            else:
                self._laws[ep.name] = cls
                self.origin[ep.name] = ep.dist.name if ep.dist is not None else ep.value.split(":")[0]

    def __getitem__(self, name: str) -> type[Law]:
        if name not in self._laws:
            self._load()
        return self._laws[name]

    def __contains__(self, name: object) -> bool:
        if name not in self._laws:
            self._load()
        return name in self._laws

    def __iter__(self) -> Iterator[str]:
        self._load()
        return iter(self._laws)

    def __len__(self) -> int:
        self._load()
        return len(self._laws)


LAWS = _Laws(BUILTIN_LAWS)
TRAJECTORIES = {cls.name: cls for cls in (Constant, Quintic, Sines, TaskQuintic)}
PLANTS = {cls.name: cls for cls in (RigidPlant,)}
FILTERS = {cls.name: cls for cls in (Differentiator,)}
KINDS = {"law": LAWS, "trajectory": TRAJECTORIES, "plant": PLANTS, "filter": FILTERS}
