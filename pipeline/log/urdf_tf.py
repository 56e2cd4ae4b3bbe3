"""The URDF's joint tree as parent -> child transforms, for /tf and /tf_static.

For joint j with origin T_o (xyz, rpy) and axis a: T = T_o Rot(a, q_j) (revolute, continuous)
or T_o Trans(a q_j) (prismatic); fixed joints (and joints not in the model, e.g. locked
fingers, at 0) are static. Pure numpy, independent of pinocchio (tests compare the two).
"""
from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """The rotation of URDF roll-pitch-yaw angles, R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle(a: np.ndarray, th: float) -> np.ndarray:
    """The rotation by th about axis a (Rodrigues)."""
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = np.zeros(4)
    q[i] = 0.25 * s
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    q[3] = (R[k, j] - R[j, k]) / s
    return q


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: type, parent and child links, origin and axis."""
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4
    axis: np.ndarray


def parse_joints(urdf: str) -> list[UrdfJoint]:
    """The joints of a URDF document, in document order (read once per process and document: a
    sweep's runs record the same robot; the joints are not to be changed)."""
    return list(_parsed(urdf))


@functools.lru_cache(maxsize=16)
def _parsed(urdf: str) -> tuple[UrdfJoint, ...]:
    root = ET.fromstring(urdf)
    out = []
    for j in root.findall("joint"):
        o = j.find("origin")
        xyz = [float(v) for v in (o.get("xyz", "0 0 0").split() if o is not None else [0, 0, 0])]
        rpy = [float(v) for v in (o.get("rpy", "0 0 0").split() if o is not None else [0, 0, 0])]
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(*rpy)
        T[:3, 3] = xyz
        ax = j.find("axis")
        axis = np.array([float(v) for v in ax.get("xyz").split()]) if ax is not None else np.array([1.0, 0, 0])
        T.flags.writeable = axis.flags.writeable = False  # (shared by every reader of this document)
        out.append(UrdfJoint(j.get("name"), j.get("type"), j.find("parent").get("link"),
                             j.find("child").get("link"), T, axis))
    return tuple(out)


class TfTree:
    """Transforms of the URDF tree for joint values given in the model's joint order."""

    def __init__(self, urdf: str, joint_names: list[str]):
        self.joints = parse_joints(urdf)
        index = {n: i for i, n in enumerate(joint_names)}
        self.moving = [(j, index[j.name]) for j in self.joints if j.type != "fixed" and j.name in index]
        self.static = [j for j in self.joints if j.type == "fixed" or j.name not in index]

    @staticmethod
    def transform(j: UrdfJoint, q: float) -> np.ndarray:
        """The parent -> child transform of joint j at position q (4x4)."""
        M = np.eye(4)
        if j.type in ("revolute", "continuous"):
            M[:3, :3] = axis_angle(j.axis, q)
        elif j.type == "prismatic":
            M[:3, 3] = j.axis / np.linalg.norm(j.axis) * q  # a unit axis, as URDF parsers make it
        return j.origin @ M

    def static_transforms(self):
        """(parent, child, transform) of every fixed joint."""
        return [(j.parent, j.child, j.origin) for j in self.static]

    def moving_transforms(self, q):
        """(parent, child, transform) of every moving joint at the joint positions q."""
        return [(j.parent, j.child, self.transform(j, float(q[k]))) for j, k in self.moving]

    def world_pose(self, link: str, q) -> np.ndarray:
        """Pose of `link` in the root link frame (composes the chain)."""
        by_child = {j.child: j for j in self.joints}
        values = {j.name: float(q[k]) for j, k in self.moving}
        T = np.eye(4)
        while link in by_child:
            j = by_child[link]
            T = self.transform(j, values.get(j.name, 0.0)) @ T
            link = j.parent
        return T


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (k, 4) arrays of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=1)


class MovingFrames:
    """All moving joints at once: translation and quaternion of parent -> child (vectorised).

    A revolute joint's quaternion is q0 (x) [a sin(th/2), cos(th/2)] = sin(th/2) u + cos(th/2) q0
    with u = q0 (x) [a, 0] fixed; its translation is the origin's. A prismatic joint's is
    p0 + R0 a th, its quaternion q0."""

    def __init__(self, tree: TfTree):
        self.frames = [(j.parent, j.child) for j, _ in tree.moving]
        self.index = np.array([k for _, k in tree.moving], dtype=int)
        self.kind = np.array([j.type == "prismatic" for j, _ in tree.moving])
        self.axis = np.array([j.axis / np.linalg.norm(j.axis) for j, _ in tree.moving]).reshape(-1, 3)
        self.p0 = np.array([j.origin[:3, 3] for j, _ in tree.moving]).reshape(-1, 3)
        self.R0 = np.array([j.origin[:3, :3] for j, _ in tree.moving]).reshape(-1, 3, 3)
        self.q0 = np.array([quaternion_xyzw(R) for R in self.R0]).reshape(-1, 4)
        rev = ~self.kind
        self.u = np.where(rev[:, None], quat_mul(self.q0, np.hstack([self.axis, np.zeros((len(rev), 1))])), 0.0)
        self.d = np.where(self.kind[:, None], np.einsum("kij,kj->ki", self.R0, self.axis), 0.0)
        self.half = np.where(rev, 0.5, 0.0)  # th/2 for revolute joints, 0 for prismatic ones
        self.lin = np.where(self.kind, 1.0, 0.0)

    def __call__(self, q: np.ndarray):
        p, quat = self.many(np.asarray(q, dtype=float)[None, :])
        return p[0], quat[0]

    def many(self, Q: np.ndarray):
        """Translations (m, k, 3) and quaternions xyzw (m, k, 4) of the k moving frames for m
        configurations (rows of Q)."""
        th = np.asarray(Q, dtype=float)[:, self.index]                      # (m, k)
        half = th * self.half
        quat = np.sin(half)[..., None] * self.u + np.cos(half)[..., None] * self.q0
        p = self.p0 + (th * self.lin)[..., None] * self.d
        return p, quat
