"""`mocosim view`: a run (and its derived validation signals) as one rerun recording.

The only module that imports rerun. It logs, on a `sim_time` timeline (duration from 0):
- the robot in 3D: the URDF through rerun's URDF loader (meshes only from package:// paths
  inside the installed robot packages: see urdf_files) and one transform column per moving joint;
- every signal of the log as scalar series under its topic (JointState fields per joint name);
- derived signals given by the validation pipeline under /derived;
and a blueprint grouping joint positions with the reference, errors, torques and V.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.urdf import UrdfTree

from . import log_contract as LC
from .logreader import RunLog
from .urdf_files import confined_urdf, known_roots, package_path

TIMELINE = "sim_time"


def series_views(log: RunLog, derived: dict) -> list[tuple[str, list[str]]]:
    """(title, entity path patterns) of each time-series view, only with what the run recorded."""
    out = []
    if LC.JOINT_STATES in log.signals:
        out.append(("q vs q_d", [f"{LC.JOINT_STATES}/position/**"]
                    + ([f"{LC.REFERENCE}/position/**"] if LC.REFERENCE in log.signals else [])))
    if LC.CONTROLLER_ERROR in log.signals:
        out.append(("errors", [f"{LC.CONTROLLER_ERROR}/**"]))
    torques = [f"{t}/**" for t in (LC.CONTROLLER_TAU,) if t in log.signals]
    if LC.JOINT_STATES in log.signals:
        torques.append(f"{LC.JOINT_STATES}/effort/**")
    if torques:
        out.append(("torques", torques))
    lyap = [f"{LC.unit_topic('controller', 'V')}/**"] if LC.unit_topic("controller", "V") in log.signals else []
    lyap += ["/derived/V/**"] if "V" in derived else []
    if lyap:
        out.append(("V", lyap))
    vdot = [f"/derived/{k}/**" for k in ("V_dot_numeric", "V_dot_closed_form") if k in derived]
    if vdot:
        out.append(("V_dot", vdot))
    rest = [f"/derived/{k}/**" for k in derived if not k.startswith("V")]
    if rest:
        out.append(("derived", rest))
    return out


def _blueprint(log: RunLog, derived: dict) -> rrb.Blueprint:
    series = [rrb.TimeSeriesView(name=title, origin="/", contents=contents)
              for title, contents in series_views(log, derived)]
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial3DView(name="robot", origin="/"),
                                        rrb.Grid(*series)), collapse_panels=True)


def recording_id(log: RunLog) -> str:
    return log.metadata.get(LC.RUN_INFO, {}).get("scenario_sha256", "")[:32] or log.path.stem


def build_recording(log: RunLog, application_id: str = "mocosim") -> rr.RecordingStream:
    """A rerun RecordingStream for this run (its recording id is stable across tools)."""
    return rr.RecordingStream(application_id, recording_id=recording_id(log))


def _log_everything(rec: rr.RecordingStream, log: RunLog, derived: dict):
    urdf = log.attachments.get(LC.URDF)
    if urdf:
        # the log's URDF is data: it may name only meshes inside the installed robot packages
        roots = known_roots()
        urdf, dropped = confined_urdf(urdf, roots)
        if dropped:
            import sys
            print(f"notice: {log.path}: robot.urdf names {len(dropped)} file(s) outside the robot packages; "
                  f"not read: {', '.join(dropped[:3])}", file=sys.stderr)
        saved = os.environ.get("ROS_PACKAGE_PATH")
        os.environ["ROS_PACKAGE_PATH"] = package_path(roots)
        try:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "robot.urdf"
                path.write_bytes(urdf)
                rec.log_file_from_path(path, static=True)
                tree = UrdfTree.from_file_path(path)
        finally:
            if saved is None:
                os.environ.pop("ROS_PACKAGE_PATH", None)
            else:
                os.environ["ROS_PACKAGE_PATH"] = saved
        js = log.signals.get(LC.JOINT_STATES)
        if js is not None and "position" in js.fields:
            names = _joint_names(log)
            index = [rr.TimeColumn(TIMELINE, duration=js.t_ns.astype("timedelta64[ns]"))]
            for joint in tree.joints():
                if joint.joint_type == "fixed" or joint.name not in names:
                    continue
                values = js.fields["position"][:, names.index(joint.name)]
                rec.send_columns(f"/transforms/{joint.name}", indexes=index,
                                 columns=joint.compute_transform_columns(values.tolist(), clamp=False))
    names = _joint_names(log)
    for topic, sig in log.signals.items():
        index = [rr.TimeColumn(TIMELINE, duration=sig.t_ns.astype("timedelta64[ns]"))]
        for field, values in sig.fields.items():
            per_joint = sig.schema.endswith("JointState") or (names and values.shape[1] == len(names))
            labels = names if per_joint else (sig.labels or [])
            base = f"{topic}/{field}" if sig.schema.endswith("JointState") else topic
            for j in range(values.shape[1]):
                label = labels[j] if j < len(labels) else str(j)
                rec.send_columns(f"{base}/{label}", indexes=index, columns=rr.Scalars.columns(scalars=values[:, j]))
    for name, (t, values) in derived.items():
        values = np.asarray(values, dtype=float)
        values = values.reshape(len(t), -1)
        for j in range(values.shape[1]):
            path = f"/derived/{name}" if values.shape[1] == 1 else f"/derived/{name}/{j}"
            rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=float))],
                             columns=rr.Scalars.columns(scalars=values[:, j]))
    rec.send_blueprint(_blueprint(log, derived))


def _joint_names(log: RunLog) -> list[str]:
    from .validate import _model_from_log

    model = _model_from_log(log, "plant")  # a UserError when the attachment is not a model
    return model.joint_names if model is not None else []


VIEWER_PORT = 9876


def _viewer_listening(port: int = VIEWER_PORT) -> bool:
    import socket

    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def view(log: RunLog, derived: dict | None = None, save: Path | None = None, spawn: bool = True) -> None:
    """Write an .rrd (`save`), or show the run in a spawned (or already running) viewer.

    Raises:
        ViewerError: no viewer could be started or reached (use `save` on a headless machine).
    """
    import sys

    rec = build_recording(log)
    part = None
    if save is not None:  # written as <name>.part, renamed when complete
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        part = Path(save).with_name(f".{Path(save).name}.part")
        rec.save(str(part))
    elif spawn:
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ViewerError("no display (DISPLAY and WAYLAND_DISPLAY are unset): write a recording with "
                              "--save OUT.rrd and open it where there is one (`rerun OUT.rrd`)")
        # the viewer ships with rerun-sdk, next to this interpreter
        os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
        try:
            rec.spawn(port=VIEWER_PORT)
        except RuntimeError as exc:
            raise ViewerError(f"could not start the rerun viewer ({str(exc).splitlines()[0]}); "
                              "use --save OUT.rrd instead") from None
        if not _viewer_listening():
            raise ViewerError("the rerun viewer did not start; use --save OUT.rrd instead")
    else:
        if not _viewer_listening():
            raise ViewerError(f"no rerun viewer is listening on port {VIEWER_PORT}: start `rerun` first, "
                              "or leave out --no-spawn, or use --save OUT.rrd")
        rec.connect_grpc()
    try:
        _log_everything(rec, log, derived or {})
        try:
            rec.flush(timeout_sec=30.0)
        except RuntimeError as exc:
            raise ViewerError(f"the recording did not reach the viewer ({exc})") from None
    except BaseException:
        rec.disconnect()
        if part is not None:  # nothing half-written is left behind
            part.unlink(missing_ok=True)
        raise
    rec.disconnect()
    if part is not None:
        os.replace(part, save)


class ViewerError(Exception):
    """The viewer could not be started or reached."""


def rrd_entities(path: Path) -> set[str]:
    """Entity paths in an .rrd file (rerun's own reader)."""
    from rerun.chunk import RrdReader

    out = set()
    reader = RrdReader(path)
    for store in reader.recordings():
        for chunk in reader.stream(store=store):
            out.add(chunk.entity_path)
    return out


def mcap_to_rrd(mcap: Path, rrd: Path) -> None:
    """`rerun mcap convert` of a log (the rerun CLI that ships with rerun-sdk)."""
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("rerun")
    cmd = [str(exe) if exe.exists() else "rerun", "mcap", "convert", str(mcap), "-o", str(rrd)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
