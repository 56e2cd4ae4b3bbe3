"""What `mocosim view` shows, checked as data (pipeline.view_content) and read back from the .rrd
with rerun's own reader: the estimates by parameter name against the plant's true values, the
end-effector position from the kinematics, the events at the instants the validator reports."""
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation.validate import validate_log
from mocosim.pipeline.view import plant_model, rrd_entities, view
from mocosim.pipeline.view_content import content, parameter_names

ROOT = Path(__file__).resolve().parent.parent


def _run(tmp_path, cache, scenario, *overrides):
    sc = Scenario.load(ROOT / "scenarios" / scenario, list(overrides))
    path, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    return read_log(path), validate_log(path)


def _blueprint_views(bp, kind: str) -> list:
    """Every view of a rerun blueprint of one kind ("TimeSeriesView", "TextLogView"), depth first."""
    found = []

    def walk(node):
        for child in getattr(node, "contents", None) or []:
            if not isinstance(child, str):
                walk(child)
        if type(node).__name__ == kind:
            found.append(node)

    walk(bp.root_container)
    return found


def test_parameter_names_follow_the_chi_layout():
    names = parameter_names(2)
    assert [n for _, n in names[:10]] == ["M1", "MX1", "MY1", "MZ1", "XX1", "XY1", "YY1", "XZ1", "YZ1", "ZZ1"]
    assert [n for _, n in names[20:]] == ["Ia1", "Ia2", "Fv1", "Fv2", "Fc1", "Fc2", "Foff1", "Foff2"]
    assert {g for g, _ in names} == {"body 1", "body 2", "drives"} and len(names) == 28


def test_adaptive_estimates_by_name_with_the_true_values(tmp_path, cache):
    log, report = _run(tmp_path, cache, "planar2_adaptive_slotine_li.yaml", "duration=0.2")
    plant = plant_model(log)
    c = content(log, report.derived, report.results, plant)
    by_path = {s.path: s for s in c.series}
    chi_hat = log.signals["/controller/chi_hat"].fields["data"]
    # M2 and ZZ2 of the plant written out from pinocchio's body 2: its mass, and its inertia about
    # the joint axis z through the joint origin (parallel axes from the centre of mass)
    body = plant.model.inertias[2]
    c_xy = body.lever[0] ** 2 + body.lever[1] ** 2
    assert by_path["/parameters/body_2/M2/true"].y.tolist() == [body.mass, body.mass]
    assert by_path["/parameters/body_2/ZZ2/true"].y[0] == pytest.approx(body.inertia[2, 2] + body.mass * c_xy, rel=1e-12)
    assert np.array_equal(by_path["/parameters/body_2/ZZ2/estimate"].y, chi_hat[:, 19])
    assert by_path["/parameters/body_2/ZZ2/estimate"].name == "ZZ2 estimate"
    assert by_path["/parameters/drives/Fv1/estimate"].name == "Fv1 estimate"
    assert np.array_equal(by_path["/parameters/drives/Fv1/estimate"].y, chi_hat[:, 22])
    views = dict(c.parameter_views)  # one view per family of one unit, every body's in it
    assert list(views) == ["estimates: masses [kg]", "estimates: first moments [kg m]", "estimates: inertias [kg m^2]",
                           "estimates: viscous friction [N m s/rad]", "estimates: Coulomb friction and offset [N m]"]
    assert views["estimates: masses [kg]"] == ["/parameters/body_1/M1/**", "/parameters/body_2/M2/**"]
    assert "/parameters/drives/Ia2/**" in views["estimates: inertias [kg m^2]"]
    colour = {p: s.color for p, s in by_path.items()}  # a body's (its joint's) colour, whatever the family
    assert colour["/parameters/body_1/M1/estimate"] != colour["/parameters/body_2/M2/estimate"]
    assert colour["/parameters/body_1/M1/estimate"] == colour["/parameters/body_1/ZZ1/estimate"] == \
        colour["/parameters/drives/Ia1/estimate"]
    assert sorted(p for ps in views.values() for p in ps) == sorted(
        f"/parameters/{g.replace(' ', '_')}/{nm}/**" for g, nm in parameter_names(2))
    # the V view holds the validator's V and the largest V each step may reach
    allowed = by_path["/derived/V_allowed"]
    ly = next(r for r in report.results if r.check == "lyapunov_nonincreasing")
    V = report.derived["V"][1]
    assert np.all(allowed.y >= V[:-1])
    assert np.array_equal(allowed.t_ns, np.round(report.derived["V"][0][1:] * 1e9).astype(np.int64))
    assert ly.passed and np.all(V[1:] <= allowed.y)   # a passing run stays under it
    view(log, report.derived, save=tmp_path / "a.rrd", results=report.results)
    ents = rrd_entities(tmp_path / "a.rrd")
    assert {"/parameters/body_2/ZZ2/true", "/parameters/body_2/ZZ2/estimate", "/derived/V_allowed", "/checks"} <= ents
    assert not any("/chi_hat" in e for e in ents)  # shown by name, not by index


def test_task_views_show_the_end_effector_from_the_kinematics(tmp_path, cache):
    log, report = _run(tmp_path, cache, "panda_task_computed_torque.yaml", "duration=0.05")
    plant = plant_model(log)
    c = content(log, report.derived, report.results, plant)
    views = dict(c.views)
    assert views["p vs p_d (end effector) [m]"] == ["/derived/p/x", "/derived/p/y", "/derived/p/z",
                                                "/trajectory/X_d/x", "/trajectory/X_d/y", "/trajectory/X_d/z"]
    assert views["e_x (task error) [m, rad]"] == [f"/controller/e_x/{a}" for a in ("x", "y", "z", "rx", "ry", "rz")]
    q = log.signals["/joint_states"].fields["position"]
    p = next(s for s in c.series if s.path == "/derived/p/y")
    k = len(q) // 2
    model, data = plant.model, plant.model.createData()
    pin.framesForwardKinematics(model, data, q[k])
    assert p.y[k] == pytest.approx(data.oMf[plant.ee_id].translation[1], abs=1e-12)


def test_events_mark_the_first_violation_and_the_end_of_the_run(tmp_path, cache):
    """20 ms of actuator latency breaks [14.22]'s error dynamics: the ERROR event sits at the
    instant the validator reports, the WARN at the worst point, and the run's end is an event."""
    log, report = _run(tmp_path, cache, "planar2_computed_torque.yaml", "duration=0.3", "latency.actuator=20ms")
    c = content(log, report.derived, report.results, plant_model(log))
    failed = next(r for r in report.results if r.check == "error_dynamics")
    assert failed.passed is False and failed.t_first is not None
    errors = [e for e in c.events if e.level == "ERROR"]
    assert errors and errors[0].t == failed.t_first and errors[0].text.startswith("error_dynamics [chapter")
    assert any(e.level == "ERROR" and e.t == failed.t_worst and e.text.startswith("error_dynamics: worst point: margin")
               for e in c.events)
    assert c.events[-1].text == "run completed at t = 0.3 s" and c.events[-1].t == pytest.approx(0.3)
    assert [e.t for e in c.events] == sorted(e.t for e in c.events)
    skipped = [r for r in report.results if r.passed is None]
    assert len([e for e in c.events if e.level == "DEBUG"]) == len(skipped)


def test_every_series_of_a_view_is_named_and_a_joint_keeps_its_colour(tmp_path, cache):
    from mocosim.pipeline.view import rrd_series_names

    log, report = _run(tmp_path, cache, "planar2_adaptive_slotine_li.yaml", "duration=0.05")
    view(log, report.derived, save=tmp_path / "r.rrd", results=report.results)
    names = rrd_series_names(tmp_path / "r.rrd")
    c = content(log, report.derived, report.results, plant_model(log))
    for title, paths in c.views + c.parameter_views:
        for path in paths:
            if path.endswith("/**"):  # every series under it
                under = [s.path for s in c.series if s.path.startswith(path[:-2])]
                assert under and all(names.get(p) for p in under), (title, path)
            else:
                assert names.get(path), (title, path)
    assert names["/joint_states/position/joint2"] == "q joint2" and names["/reference/position/joint2"] == "q_d joint2"
    colour = {s.path: s.color for s in c.series}
    for joint in ("joint1", "joint2"):  # one hue per joint across views; the reference translucent
        rgb = {colour[f"{t}/{joint}"][:3] for t in ("/joint_states/position", "/reference/position",
                                                    "/controller/error/position", "/controller/tau/effort")}
        assert len(rgb) == 1
        assert colour[f"/reference/position/{joint}"][3] < colour[f"/joint_states/position/{joint}"][3] == 255
    assert colour["/joint_states/position/joint1"][:3] != colour["/joint_states/position/joint2"][:3]


def test_one_kind_of_geometry_and_a_light_recording_with_the_collision_shapes(tmp_path, cache):
    import xml.etree.ElementTree as ET

    from mocosim.pipeline.log.urdf_files import geometry

    log, report = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.5")
    urdf = log.attachments["robot.urdf"]
    for keep, suffix in (("visual", ".dae"), ("collision", ".stl")):
        tree = ET.fromstring(geometry(urdf, keep))
        assert not tree.findall(".//collision")
        files = [m.get("filename") for m in tree.iter("mesh")]
        assert files and all(f.endswith(suffix) for f in files)
    sizes = {}
    for meshes in ("visual", "collision", "none"):
        view(log, report.derived, save=tmp_path / f"{meshes}.rrd", results=report.results, meshes=meshes)
        sizes[meshes] = (tmp_path / f"{meshes}.rrd").stat().st_size
    assert sizes["collision"] - sizes["none"] <= 2_000_000 < sizes["visual"] - sizes["none"]
    assert any("/collision" not in e and "geometr" in e for e in rrd_entities(tmp_path / "collision.rrd"))


def test_a_failing_lyapunov_check_names_its_worst_increase(tmp_path, cache):
    """4.5 ms of actuator latency breaks [14.16]: the worst point's event is an ERROR that names the
    worst increase of V (what a user looks for), not only the summed margin."""
    log, report = _run(tmp_path, cache, "panda_pd_gravity.yaml", "latency.actuator=4.5ms", "latency.initial=first")
    c = content(log, report.derived, report.results, plant_model(log))
    r = next(r for r in report.results if r.check == "lyapunov_nonincreasing")
    assert r.passed is False
    e = next(e for e in c.events if e.t == r.t_worst and e.text.startswith("lyapunov_nonincreasing: worst point"))
    assert e.level == "ERROR"
    assert e.text == (f"lyapunov_nonincreasing: worst point: worst increase {r.values['worst_increase']:.3g} J "
                      f"(margin {r.margin:.3g} J)")


@pytest.mark.parametrize("scenario, V_unit", [("planar2_computed_torque.yaml", "rad^2/s^2"),
                                              ("panda_pd_gravity.yaml", "J")])
def test_every_view_says_its_units_and_hides_its_legend(tmp_path, cache, scenario, V_unit):
    """Each time-series view's name gives its units in brackets (V's from its law: the
    error equation's rad^2/s^2 for computed torque, J for the energy of PD + gravity); the
    blueprint hides the legends (a dozen entries covered the plots: hovering names each series)."""
    from mocosim.pipeline import view

    log, report = _run(tmp_path, cache, scenario, "duration=0.1")
    c = content(log, report.derived, report.results, plant_model(log))
    titles = [t for t, _ in c.views]
    assert "q vs q_d [rad]" in titles and "torque [N m]: commanded, applied" in titles  # (the unit before a cut)
    assert f"V [{V_unit}]" in titles
    assert all("[" in t and "]" in t for t in titles if t != "derived"), titles
    series = _blueprint_views(view._blueprint(c), "TimeSeriesView")
    assert len(series) == len(c.views) + len(c.parameter_views)
    for v in series:
        legend = v.properties["PlotLegend"]
        assert list(legend.visible.as_arrow_array().to_pylist()) == [False], v.name


def test_the_camera_frames_the_whole_robot_along_the_run(tmp_path, cache):
    """The 3D view's eye looks at the centre of the ball that holds the robot's base, joints and end
    effector along the run (pinocchio's placements, padded by the links' size), from EYE_DISTANCE
    radii away with z up: the base and the tool are in view (checked by screenshot when it was made)."""
    import pinocchio as pin

    from mocosim.pipeline import view
    from mocosim.pipeline.view_content import LINK_MARGIN

    log, report = _run(tmp_path, cache, "panda_pd_gravity.yaml", "duration=0.2")
    plant = plant_model(log)
    c = content(log, report.derived, report.results, plant)
    centre, radius = c.frame
    q = log.signal("/joint_states").fields["position"]
    data = plant.model.createData()
    for k in (0, len(q) // 2, len(q) - 1):
        pin.framesForwardKinematics(plant.model, data, q[k])
        pts = [np.zeros(3)] + [data.oMi[j].translation for j in range(1, plant.model.njoints)]
        assert max(np.linalg.norm(p - centre) for p in pts) <= radius - LINK_MARGIN + 1e-9
    eye = view._eye(c.frame)
    pos = np.array(eye.position.as_arrow_array().to_pylist()[0])
    target = np.array(eye.look_target.as_arrow_array().to_pylist()[0])
    assert np.allclose(target, centre, atol=1e-6)
    assert np.linalg.norm(pos - centre) == pytest.approx(view.EYE_DISTANCE * radius, rel=1e-6)
    assert pos[2] > centre[2]  # from above


def test_task_laws_draw_the_end_effector_path_and_the_desired_one_in_3d(tmp_path, cache):
    """For a task law the 3D view holds p (the end effector along the logged q, pinocchio's frame
    placement) and p_d (the trajectory's X_d position) as paths; a joint law holds none."""
    import pinocchio as pin

    log, report = _run(tmp_path, cache, "panda_task_computed_torque.yaml", "duration=0.3")
    plant = plant_model(log)
    c = content(log, report.derived, report.results, plant)
    paths = {p: pts for p, pts, _, _ in c.paths3d}
    assert set(paths) == {"/paths/p", "/paths/p_d"}
    q = log.signal("/joint_states").fields["position"]
    data = plant.model.createData()
    want = []
    for x in q:
        pin.framesForwardKinematics(plant.model, data, x)
        want.append(data.oMf[plant.ee_id].translation.copy())
    assert np.allclose(paths["/paths/p"], np.array(want), atol=1e-12)
    assert np.array_equal(paths["/paths/p_d"], log.signal("/trajectory/X_d").fields["data"][:, :3])
    log, report = _run(tmp_path / "j", cache, "panda_pd_gravity.yaml", "duration=0.05")
    assert content(log, report.derived, report.results, plant_model(log)).paths3d == []


def test_a_timed_lines_draws_have_their_view(tmp_path, cache):
    """A run whose actuator delay is drawn per sample with losses: its /timing/actuator (delay, lost,
    compute time, overrun per sample sent) in one view, read back from the .rrd; a run without timing
    models has no such view."""
    log, report = _run(tmp_path, cache, "planar2_computed_torque.yaml", "duration=0.2",
                       "latency.actuator={dist: uniform, low: 1ms, high: 3ms}", "latency.loss.actuator=0.1")
    views = dict(content(log, report.derived, report.results, plant_model(log)).views)
    title = "timing: each sample's delay and compute time [s]"
    assert views[title] == ["/timing/actuator/delay_s", "/timing/actuator/compute_s"]
    assert views["timing: lost and overrun samples [0/1]"] == ["/timing/actuator/lost", "/timing/actuator/overrun"]
    view(log, report.derived, save=tmp_path / "t.rrd", results=report.results)
    assert {"/timing/actuator/delay_s", "/timing/actuator/lost"} <= rrd_entities(tmp_path / "t.rrd")
    from mocosim.pipeline import view as V

    c = content(log, report.derived, report.results, plant_model(log))
    ranges = {str(v.name): (None if v.properties.get("ScalarAxis") is None
                            else v.properties["ScalarAxis"].range.as_arrow_array().to_pylist())
              for v in _blueprint_views(V._blueprint(c), "TimeSeriesView")}
    flags = "timing: lost and overrun samples [0/1]"
    assert ranges[flags] == [[-0.05, 1.05]]  # 0 and 1 in view, not a scale to 0.5 of a run of zeros
    assert all(r is None for k, r in ranges.items() if k != flags)
    plain, rep = _run(tmp_path / "p", cache, "planar2_computed_torque.yaml", "duration=0.2")
    assert title not in dict(content(plain, rep.derived, rep.results, plant_model(plain)).views)


def test_V_spanning_decades_has_a_view_of_its_log10(tmp_path, cache):
    """Computed torque converging for 1.5 s: the validator's V falls by more than 3 decades, so beside
    the linear view a log10 V view shows it (rerun has no log axis); its values are log10 of the
    validator's V. A run of 0.05 s, over which V spans less than 3 decades, has no such view."""
    log, report = _run(tmp_path, cache, "planar2_computed_torque.yaml", "duration=1.5")
    c = content(log, report.derived, report.results, plant_model(log))
    views = dict(c.views)
    t, V = report.derived["V"]
    V = np.asarray(V, float).reshape(-1)
    assert np.log10(V.max() / V[V > 0].min()) > 3
    assert views["log10 V [log10 rad^2/s^2]"] == ["/derived/log10_V"]
    s = next(x for x in c.series if x.path == "/derived/log10_V")
    floor = V[V > 0].min()
    np.testing.assert_allclose(s.y, np.log10(np.maximum(V, floor)), rtol=0, atol=1e-12)
    assert s.name == "log10 V (validator)" and list(s.t_ns) == list(np.round(np.asarray(t) * 1e9).astype(np.int64))
    short, rep = _run(tmp_path / "s", cache, "planar2_computed_torque.yaml", "duration=0.05")
    V = np.asarray(rep.derived["V"][1], float).reshape(-1)
    assert 0 < np.log10(V.max() / V[V > 0].min()) <= 3
    assert not any(t.startswith("log10 V") for t, _ in content(short, rep.derived, rep.results, plant_model(short)).views)


def test_the_check_events_view_gives_its_body_the_width(tmp_path, cache):
    """The events table shows the time (the timeline), the level and the body (check, verdict, value),
    the entity path (always /checks/...) hidden."""
    from mocosim.pipeline import view

    log, report = _run(tmp_path, cache, "planar2_computed_torque.yaml", "duration=0.1")
    found = _blueprint_views(view._blueprint(content(log, report.derived, report.results, plant_model(log))),
                             "TextLogView")
    assert len(found) == 1 and str(found[0].name) == "check events"
    cols = found[0].properties["TextLogColumns"].text_log_columns.as_arrow_array().to_pylist()
    assert [(c["kind"], c["visible"]) for c in cols] == [(1, False), (2, True), (3, True)]  # path, level, body
