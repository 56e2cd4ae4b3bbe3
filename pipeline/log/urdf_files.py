"""The files a URDF from a log may name (meshes, textures), confined to known package roots.

A log travels; its `robot.urdf` is data. rerun's URDF loader reads every `filename` it names
(absolute paths, `file://`, paths relative to the URDF, `package://` through ROS_PACKAGE_PATH),
so a crafted log could make `mocosim view --save` copy any readable file into the recording.
`confined_urdf` keeps only `package://<package>/<path>` references whose file lies inside
`<root>/<package>` for one of the given roots (no `..`, no symlink out), and drops the
<visual>/<collision> (or <texture>) that names anything else.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import UserError

_PACKAGE = re.compile(r"package://([A-Za-z0-9_.-]+)/(.+)")


def resolve_package_file(ref: str, roots: list[Path]) -> Path | None:
    """The file a `package://pkg/path` reference names inside one of `roots`, or None."""
    m = _PACKAGE.fullmatch(ref.strip())
    if not m or m.group(1) in (".", ".."):
        return None
    pkg, rel = m.group(1), m.group(2)
    if rel.startswith("/") or "\\" in rel or any(part in ("", ".", "..") for part in rel.split("/")):
        return None
    for root in roots:
        base = (Path(root) / pkg).resolve()
        candidate = (base / rel).resolve()
        if candidate.is_file() and candidate.is_relative_to(base):
            return candidate
    return None


def confined_urdf(text: bytes, roots: list[Path]) -> tuple[bytes, list[str]]:
    """(the URDF with every file reference outside `roots` removed, the references removed)."""
    try:
        tree = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UserError(f"the robot.urdf attachment is not well-formed XML ({exc})") from None
    parent = {child: node for node in tree.iter() for child in node}
    dropped = []
    for node in list(tree.iter()):
        ref = node.get("filename")
        if ref is None or resolve_package_file(ref, roots) is not None:
            continue
        dropped.append(ref[:200])
        victim = node
        while victim.tag not in ("visual", "collision", "texture") and victim in parent:
            victim = parent[victim]
        holder = parent.get(victim)
        if holder is not None:
            holder.remove(victim)
    return ET.tostring(tree), dropped


MESHES = ("visual", "collision", "none")


def geometry(text: bytes, keep: str) -> bytes:
    """The URDF with one kind of geometry, so a recording embeds one set of meshes: `visual`
    (what the robot looks like) or `collision` (coarse and light: the panda's visual meshes
    are 11 MB, its collision meshes 0.14 MB), drawn as the visual."""
    tree = ET.fromstring(text)
    for link in tree.iter("link"):
        visual, collision = link.findall("visual"), link.findall("collision")
        for node in visual + collision:
            link.remove(node)
        for node in (visual if keep == "visual" else collision):
            node.tag = "visual"
            link.append(node)
    return ET.tostring(tree)


def known_roots() -> list[Path]:
    """The package roots meshes may come from: the installed robot descriptions'."""
    from mocosim.controllers.robots import example_robot_data_dir

    try:
        return [example_robot_data_dir().parent]
    except FileNotFoundError:
        return []


def package_path(roots: list[Path]) -> str:
    """The roots as a search path (os.pathsep-separated), as ROS_PACKAGE_PATH takes it."""
    return os.pathsep.join(str(r) for r in roots)
