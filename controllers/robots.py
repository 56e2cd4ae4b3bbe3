"""Built-in robots as *robot specs*: plain, JSON-able dicts that fully describe a robot.

A spec is what travels inside an FMU's resources and inside an MCAP log, so a model can be
rebuilt anywhere from it alone:

    {name, urdf (text), locked_joints, ee_frame, gravity [m/s^2],
     armature [kg m^2], Fv [N m s/rad], Fc [N m], Foff [N m], tau_max [N m] | None,
     q_home [rad], configurations {name: q}}

Friction is link-side: Gamma_f = Fv*dq + Fc*sign(dq) + Foff*|sign(dq)| (the last term
carries an asymmetric Coulomb friction Tc+ != -Tc-).
"""
from __future__ import annotations

import math
from pathlib import Path
import sysconfig
from typing import Any, Iterable

import numpy as np
import yaml

SHARED_DATA = Path(__file__).resolve().parent / "data"


def example_robot_data_dir() -> Path:
    """Folder that holds example-robot-data's robots (the `package://` root is its parent)."""
    base = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data"
    if not base.is_dir():
        raise FileNotFoundError(f"example-robot-data is not installed where expected: {base}")
    return base


def _read_yaml(name: str) -> dict[str, Any]:
    with open(SHARED_DATA / name) as f:
        return yaml.safe_load(f)


def _zeros(n: int) -> list[float]:
    return [0.0] * n


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (URDF convention R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    p = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        r = 0.0
        y = math.atan2(-R[0, 1], R[1, 1])
    return r, p, y


def _fmt(v: Iterable[float]) -> str:
    return " ".join(repr(float(x)) for x in v)


def _origin(xyz: Iterable[float], rpy: Iterable[float]) -> str:
    return f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'


def _inertial(mass: float, xyz: Iterable[float], rpy: Iterable[float], ixx: float, iyy: float, izz: float) -> str:
    return (f"<inertial>{_origin(xyz, rpy)}<mass value=\"{float(mass)!r}\"/>"
            f"<inertia ixx=\"{float(ixx)!r}\" ixy=\"0\" ixz=\"0\" iyy=\"{float(iyy)!r}\" iyz=\"0\" "
            f"izz=\"{float(izz)!r}\"/></inertial>")


def _visual_cylinder(length: float, radius: float, xyz: Iterable[float], rpy: Iterable[float],
                     rgba: str = "0.8 0.5 0.2 1") -> str:
    return (f"<visual>{_origin(xyz, rpy)}<geometry><cylinder length=\"{length!r}\" "
            f"radius=\"{radius!r}\"/></geometry><material name=\"m\"><color rgba=\"{rgba}\"/>"
            f"</material></visual>")


def _dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def planar2_spec() -> dict[str, Any]:
    """Slotine-Li two-link arm in a horizontal plane (no gravity), controllers/data/planar2_slotine_li.yaml."""
    p = _read_yaml("planar2_slotine_li.yaml")
    d = math.radians(p["delta_e_deg"])
    # centre of mass of link 2 at -delta_e off its axis, so that H12 = a2 + a3 c2 + a4 s2 as in the book
    c2 = (p["lce"] * math.cos(d), -p["lce"] * math.sin(d), 0.0)
    links = [
        '<link name="base"/>',
        '<joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit effort="1000" lower="-6.3" upper="6.3" velocity="100"/></joint>',
        f'<link name="link1">{_inertial(p["m1"], (p["lc1"], 0, 0), (0, 0, 0), p["I1"] / 2, p["I1"] / 2, p["I1"])}'
        f'{_visual_cylinder(p["l1"], 0.04, (p["l1"] / 2, 0, 0), (0, math.pi / 2, 0))}</link>',
        f'<joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>'
        f'<origin xyz="{p["l1"]!r} 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit effort="1000" lower="-6.3" upper="6.3" velocity="100"/></joint>',
        f'<link name="link2">{_inertial(p["me"], c2, (0, 0, 0), p["Ie"] / 2, p["Ie"] / 2, p["Ie"])}'
        f'{_visual_cylinder(2 * p["lce"], 0.03, (c2[0], c2[1], 0), (0, math.pi / 2, -d), "0.2 0.5 0.8 1")}</link>',
        f'<joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>'
        f'<origin xyz="{2 * c2[0]!r} {2 * c2[1]!r} 0" rpy="0 0 0"/></joint>',
        '<link name="tool"/>',
    ]
    urdf = '<?xml version="1.0"?>\n<robot name="planar2">\n' + "\n".join(links) + "\n</robot>\n"
    n = 2
    return dict(name="planar2", urdf=urdf, locked_joints=[], ee_frame="tool",
                gravity=[0.0, 0.0, 0.0], armature=_zeros(n), Fv=_zeros(n), Fc=_zeros(n),
                Foff=_zeros(n), tau_max=None, q_home=_zeros(n),
                configurations={"zero": _zeros(n)}, lumped=dict(p))


def puma560_spec() -> dict[str, Any]:
    """PUMA 560 from standard DH parameters, with rotor inertia and link-side friction."""
    p = _read_yaml("puma560.yaml")
    dh = p["dh"]
    n = len(dh)
    parts = ['<link name="base"/>']
    prev_M = np.eye(4)  # fixed part of the previous DH transform: joint i origin in link i-1
    for i in range(n):
        d, a, alpha = dh[i]
        M = _dh_matrix(0.0, d, a, alpha)  # Tz(d) Tx(a) Rx(alpha)
        parent = "base" if i == 0 else f"link{i}"
        parts.append(
            f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i + 1}"/>{_origin(prev_M[:3, 3], _rpy(prev_M[:3, :3]))}'
            '<axis xyz="0 0 1"/><limit effort="1000" lower="-6.3" upper="6.3" velocity="100"/></joint>')
        com = M[:3, :3] @ np.array(p["com"][i]) + M[:3, 3]
        Ixx, Iyy, Izz = (float(x) for x in p["inertia_diag_about_com"][i])
        length = math.hypot(d, a)
        vis = ""
        if length > 1e-6:  # a cylinder from the joint frame to the next one
            mid = M[:3, 3] / 2
            axis = M[:3, 3] / length
            pitch = math.acos(max(-1.0, min(1.0, axis[2])))
            yaw = math.atan2(axis[1], axis[0])
            vis = _visual_cylinder(length, 0.05, mid, (0.0, pitch, yaw))
        parts.append(f'<link name="link{i + 1}">'
                     f'{_inertial(p["mass"][i], com, _rpy(M[:3, :3]), Ixx, Iyy, Izz)}{vis}</link>')
        prev_M = M
    parts.append(f'<joint name="tool_joint" type="fixed"><parent link="link{n}"/><child link="tool"/>'
                 f'{_origin(prev_M[:3, 3], _rpy(prev_M[:3, :3]))}</joint>')
    parts.append('<link name="tool"/>')
    urdf = '<?xml version="1.0"?>\n<robot name="puma560">\n' + "\n".join(parts) + "\n</robot>\n"

    G = np.array(p["gear_ratio"], dtype=float)  # YAML 1.1 reads "200e-6" as a string: cast
    Jm = np.array(p["motor_inertia"], dtype=float)
    B = np.array(p["viscous_friction_motor"], dtype=float)
    Tc = np.array(p["coulomb_friction_motor"], dtype=float)  # [Tc+, Tc-] motor side
    # Link velocity dq > 0 is motor velocity G*dq: for G < 0 the motor-side branches swap.
    Tc_pos = np.where(G > 0, Tc[:, 0], -Tc[:, 1]) * np.abs(G)
    Tc_neg = np.where(G > 0, Tc[:, 1], -Tc[:, 0]) * np.abs(G)
    return dict(name="puma560", urdf=urdf, locked_joints=[], ee_frame="tool",
                gravity=[0.0, 0.0, -9.81], armature=(Jm * G ** 2).tolist(), Fv=(B * G ** 2).tolist(),
                Fc=((Tc_pos - Tc_neg) / 2).tolist(), Foff=((Tc_pos + Tc_neg) / 2).tolist(),
                tau_max=None, q_home=list(p["named_configurations"]["qn"]),
                configurations={k: list(v) for k, v in p["named_configurations"].items()},
                gear_ratio=G.tolist())


def _erd_spec(name: str, rel: str, locked: list[str], ee: str, q_home: list[float]) -> dict[str, Any]:
    urdf = (example_robot_data_dir() / "robots" / rel).read_text()
    return dict(name=name, urdf=urdf, locked_joints=locked, ee_frame=ee, gravity=[0.0, 0.0, -9.81],
                armature=None, Fv=None, Fc=None, Foff=None, tau_max="urdf", q_home=q_home,
                configurations={"home": q_home})


def panda_spec() -> dict[str, Any]:
    """Franka panda, fingers locked (7 DOF), from example-robot-data."""
    return _erd_spec("panda", "panda_description/urdf/panda.urdf",
                     ["panda_finger_joint1", "panda_finger_joint2"], "panda_hand_tcp",
                     [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])


def ur5_spec() -> dict[str, Any]:
    """Universal Robots UR5 (6 DOF), from example-robot-data."""
    return _erd_spec("ur5", "ur_description/urdf/ur5_robot.urdf", [], "tool0",
                     [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])


BUILTIN_ROBOTS = {
    "panda": (panda_spec, "Franka panda, 7 DOF (fingers locked), example-robot-data URDF"),
    "ur5": (ur5_spec, "Universal Robots UR5, 6 DOF, example-robot-data URDF"),
    "planar2": (planar2_spec, "Slotine-Li two-link arm in a horizontal plane (no gravity)"),
    "puma560": (puma560_spec, "PUMA 560 (Corke/Armstrong-Helouvry), rotor inertia and friction"),
}


def urdf_spec(path: str | Path, ee_frame: str | None = None, locked_joints: list[str] | None = None) -> dict[str, Any]:
    """A spec for any URDF file: no friction, no rotor inertia, limits from the URDF."""
    path = Path(path)
    text = path.read_text()
    return dict(name=path.stem, urdf=text, locked_joints=list(locked_joints or []), ee_frame=ee_frame,
                gravity=[0.0, 0.0, -9.81], armature=None, Fv=None, Fc=None, Foff=None,
                tau_max="urdf", q_home=None, configurations={}, source_path=str(path.resolve()))


def robot_spec(name_or_path: str) -> dict[str, Any]:
    """Spec of a built-in robot by name, or of a URDF file by path."""
    if name_or_path in BUILTIN_ROBOTS:
        return BUILTIN_ROBOTS[name_or_path][0]()
    if name_or_path.endswith(".urdf") or Path(name_or_path).is_file():
        return urdf_spec(name_or_path)
    raise KeyError(name_or_path)
