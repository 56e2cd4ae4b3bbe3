"""`mocosim view`: a run (and its derived validation signals) as one rerun recording.

The only module that imports rerun. It logs, on a `sim_time` timeline (duration from 0):
- the robot in 3D: the URDF through rerun's URDF loader (meshes only from package:// paths
  inside the installed robot packages: see urdf_files; visual geometry only) and one transform
  column per moving joint;
- every signal of the log and the validation's derived signals as named, coloured series, the
  check events as a text log on the same timeline (what and where: view_content);
and a blueprint of the views for the run's law family (time series in tabs, the events below).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.urdf import UrdfTree

from .log import log_contract as LC
from .log.logreader import RunLog
from .log.urdf_files import MESHES, confined_urdf, geometry, known_roots, package_path
from .view_content import content, ns

TIMELINE = "sim_time"
EVENTS = "/checks"


def series_views(log: RunLog, derived: dict, results=None) -> list[tuple[str, list[str]]]:
    """(title, entity paths) of each time-series view, only with what the run recorded."""
    c = content(log, derived, results, plant_model(log))
    return c.views + c.parameter_views


def _blueprint(c) -> rrb.Blueprint:
    def series(views):  # (legends hidden: a dozen entries cover the plot; hovering names each series)
        return [rrb.TimeSeriesView(name=title, origin="/", contents=paths, plot_legend=rrb.PlotLegend(visible=False),
                                   axis_y=rrb.ScalarAxis(range=c.y_ranges[title]) if title in c.y_ranges else None)
                for title, paths in views]

    tabs = [rrb.Grid(*series(c.views), name="signals")]
    if c.parameter_views:
        tabs.append(rrb.Grid(*series(c.parameter_views), name="parameter estimates"))
    right = rrb.Vertical(rrb.Tabs(*tabs), _events_view(), row_shares=[4, 1])
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial3DView(name="robot", origin="/", eye_controls=_eye(c.frame)),
                                        right, column_shares=[2, 3]), collapse_panels=True)


def _events_view() -> rrb.TextLogView:
    """The check events: when (the timeline), how bad (the level) and what (the body: check, verdict,
    value); the entity path (always /checks/...) hidden, so the body has the width."""
    kind = rrb.encodings.TextLogColumnKind
    columns = rrb.TextLogColumns(text_log_columns=[rrb.encodings.TextLogColumn(kind.EntityPath, visible=False),
                                                   rrb.encodings.TextLogColumn(kind.LogLevel),
                                                   rrb.encodings.TextLogColumn(kind.Body)])
    return rrb.TextLogView(name="check events", origin=EVENTS, columns=columns)


EYE_DIRECTION = (1.0, 0.8, 0.55)  # from the robot's centre towards the camera: in front, to the side, above
EYE_DISTANCE = 2.5                # radii of the robot's ball: the whole of it in the (narrow) view's field


def _eye(frame):
    """A camera that frames the whole robot along the run (view_content.robot_frame), z up; None
    without one (rerun's own)."""
    if frame is None:
        return None
    centre, radius = frame
    d = np.asarray(EYE_DIRECTION) / np.linalg.norm(EYE_DIRECTION)
    return rrb.EyeControls3D(position=centre + EYE_DISTANCE * radius * d, look_target=centre, eye_up=(0.0, 0.0, 1.0))


def recording_id(log: RunLog) -> str:
    """The rerun recording id of a log: its scenario's hash (so a re-run opens beside it), else the
    file's name."""
    return log.metadata.get(LC.RUN_INFO, {}).get("scenario_sha256", "")[:32] or log.path.stem


def build_recording(log: RunLog, application_id: str = "mocosim") -> rr.RecordingStream:
    """A rerun RecordingStream for this run (its recording id is stable across tools)."""
    return rr.RecordingStream(application_id, recording_id=recording_id(log))


def _log_everything(rec: rr.RecordingStream, log: RunLog, derived: dict, results, meshes: str):
    plant = plant_model(log)
    base = None  # the URDF's root link: the frame the 3D paths are drawn in
    urdf = log.attachments.get(LC.URDF)
    if urdf and meshes != "none":
        # the log's URDF is data: it may name only meshes inside the installed robot packages
        roots = known_roots()
        urdf, dropped = confined_urdf(urdf, roots)
        urdf = geometry(urdf, meshes)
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
                base = tree.root_link().name
        finally:
            if saved is None:
                os.environ.pop("ROS_PACKAGE_PATH", None)
            else:
                os.environ["ROS_PACKAGE_PATH"] = saved
        js = log.signals.get(LC.JOINT_STATES)
        if js is not None and "position" in js.fields:
            names = plant.joint_names if plant is not None else []
            index = [rr.TimeColumn(TIMELINE, duration=js.t_ns.astype("timedelta64[ns]"))]
            for joint in tree.joints():
                if joint.joint_type == "fixed" or joint.name not in names:
                    continue
                values = js.fields["position"][:, names.index(joint.name)]
                rec.send_columns(f"/transforms/{joint.name}", indexes=index,
                                 columns=joint.compute_transform_columns(values.tolist(), clamp=False))
    c = content(log, derived, results, plant)
    for sr in c.series:
        rec.log(sr.path, rr.SeriesLines(names=sr.name, colors=[sr.color]), static=True)
        rec.send_columns(sr.path, indexes=[rr.TimeColumn(TIMELINE, duration=sr.t_ns.astype("timedelta64[ns]"))],
                         columns=rr.Scalars.columns(scalars=sr.y))
    for path, points, name, colour in c.paths3d:  # task laws: the end effector's path and the desired one, in 3D
        rec.log(path, rr.LineStrips3D([points], colors=[colour], radii=[0.004], labels=[name]), static=True)  # 4 mm
        if base is not None:  # (in the robot's base frame, as the kinematics gives them)
            rec.log(path, rr.CoordinateFrame(base), static=True)
    if c.events:
        stamps = ns([e.t for e in c.events]).astype("timedelta64[ns]")
        rec.send_columns(EVENTS, indexes=[rr.TimeColumn(TIMELINE, duration=stamps)],
                         columns=rr.TextLog.columns(text=[e.text for e in c.events], level=[e.level for e in c.events]))
    rec.send_blueprint(_blueprint(c))


def plant_model(log: RunLog):
    """The plant's true model from the log (None without one; a UserError when it is not one)."""
    from .validation.validate import _model_from_log

    return _model_from_log(log, "plant")


VIEWER_PORT = 9876


def _viewer_listening(port: int = VIEWER_PORT) -> bool:
    import socket

    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def view(log: RunLog, derived: dict | None = None, save: Path | None = None, spawn: bool = True,
         results=None, meshes: str = "visual") -> None:
    """Write an .rrd (`save`), or show the run in a spawned (or already running) viewer;
    `derived` and `results` are the validation's signals and check results (pipeline.validate);
    `meshes` is the robot's geometry: visual, collision (light) or none.

    Raises:
        ViewerError: no viewer could be started or reached (use `save` on a headless machine).
    """
    import sys

    rec = build_recording(log)
    part = None
    if save is not None:  # written under a private temporary name (no symlink followed), renamed when complete
        import tempfile

        Path(save).parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{Path(save).name}.", suffix=".part", dir=Path(save).parent)
        os.close(fd)
        part = Path(name)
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
        if meshes not in MESHES:
            raise ValueError(f"meshes must be one of {MESHES}")
        _log_everything(rec, log, derived or {}, results, meshes)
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


def rrd_series_names(path: Path) -> dict[str, str]:
    """Entity path -> legend name of every named series in an .rrd (rerun's own reader)."""
    from rerun.chunk import RrdReader

    out = {}
    reader = RrdReader(path)
    for store in reader.recordings():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if chunk.is_static and "SeriesLines:names" in batch.schema.names:
                names = batch.column("SeriesLines:names").to_pylist()
                if names and names[-1]:
                    out[chunk.entity_path] = names[-1][0]
    return out


def mcap_to_rrd(mcap: Path, rrd: Path) -> None:
    """`rerun mcap convert` of a log (the rerun CLI that ships with rerun-sdk)."""
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("rerun")
    cmd = [str(exe) if exe.exists() else "rerun", "mcap", "convert", str(mcap), "-o", str(rrd)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
