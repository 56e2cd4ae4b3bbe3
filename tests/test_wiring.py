"""Every scenario option's expansion, traced: what the controller saw is what the plant sent,
L earlier, through the sensors the scenario asked for; the plant applies what the controller
sent, L earlier; per-unit periods hold. From the log alone, exact to round-off.

The controller's inputs are read back from its own outputs: q_seen = q_d - e, dq_seen = dq_d - e_dot
(`/reference`, `/controller/error`)."""
import numpy as np
import pytest

from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import set_dotted

MS = 1_000_000
TRACK = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0, "q_offset": [0.3, 0.5]}


def _log(tmp_path, cache, **over):
    doc = {"name": "wiring", "robot": "planar2", "period": "1ms", "duration": 0.1, "plant": {"q0": [0.3, 0.5]},
           "controller": {"law": "passivity_reference_velocity", "Kp": [400, 200], "Kd": [80, 30], "Lambda": 10},
           "trajectory": TRACK, "checks": {"converges": False}}
    for key, value in over.items():
        set_dotted(doc, key.replace("__", "."), value)
    log, res = run_scenario(Scenario(doc, "<wiring>"), tmp_path, cache_dir=cache)
    assert res.completed, res.reason
    return read_log(log)


def _seen(log):
    ref, err = log.signal("/reference"), log.signal("/controller/error")
    return ref.t_ns, ref.fields["position"] - err.fields["position"], ref.fields["velocity"] - err.fields["velocity"]


def _delayed(t_ns, t_src, x_src, latency_ns, hold):
    """x_src sampled at t_src, arriving latency_ns later: what a receiver holds at each t_ns
    (`hold` before the first arrival)."""
    out = []
    for t in t_ns:
        k = np.searchsorted(t_src, t - latency_ns, side="right") - 1
        out.append(x_src[k] if k >= 0 else hold)
    return np.array(out)


@pytest.mark.parametrize("sensor_ns", [0, 2 * MS, 1_500_000])
def test_the_controller_sees_q_and_dq_delayed_by_the_sensor_latency(tmp_path, cache, sensor_ns):
    log = _log(tmp_path, cache, latency__sensor=f"{sensor_ns}ns", latency__initial="first")
    js = log.signal("/joint_states")
    t, q_seen, dq_seen = _seen(log)
    q, dq = js.fields["position"], js.fields["velocity"]
    assert np.allclose(q_seen, _delayed(t, js.t_ns, q, sensor_ns, q[0]), atol=1e-14, rtol=0)
    assert np.allclose(dq_seen, _delayed(t, js.t_ns, dq, sensor_ns, dq[0]), atol=1e-13, rtol=0)
    if sensor_ns:
        assert not np.allclose(q_seen, q, atol=1e-9)  # the delay is visible


@pytest.mark.parametrize("actuator_ns, initial", [(3 * MS, "first"), (3 * MS, "start"), (2_500_000, 1.5)])
def test_the_plant_applies_the_torque_delayed_by_the_actuator_latency(tmp_path, cache, actuator_ns, initial):
    log = _log(tmp_path, cache, latency__actuator=f"{actuator_ns}ns", latency__initial=initial)
    cmd = log.signal("/controller/tau")
    applied = log.signal("/joint_states").fields["effort"]
    tau = cmd.fields["effort"]
    hold = {"first": tau[0], "start": np.zeros(2)}.get(initial, np.full(2, initial))
    # the applied torque recorded at t_k is what the plant holds over [t_k, t_k+1): for a
    # fractional latency the value that arrived by t_k (the next one arrives inside the step)
    expected = _delayed(cmd.t_ns, cmd.t_ns, tau, actuator_ns, hold)
    assert np.allclose(applied, expected, atol=1e-13, rtol=0)


def test_a_noisy_velocity_and_a_quantised_encoder_feed_the_controller(tmp_path, cache):
    log = _log(tmp_path, cache, plant__velocity_noise=0.01, plant__encoder_resolution=1e-3, latency__sensor="1ms",
               latency__initial="first")
    t, q_seen, dq_seen = _seen(log)
    js = log.signal("/joint_states")
    q_m, dq_m = log.signal("/plant/q_m").fields["data"], log.signal("/plant/dq_m").fields["data"]
    assert np.allclose(q_seen, _delayed(t, js.t_ns, q_m, MS, q_m[0]), atol=1e-14, rtol=0)
    assert np.allclose(dq_seen, _delayed(t, js.t_ns, dq_m, MS, dq_m[0]), atol=1e-14, rtol=0)
    assert np.allclose(q_m, np.round(js.fields["position"] / 1e-3) * 1e-3, atol=1e-12)  # quantised
    noise = dq_m - js.fields["velocity"]
    assert 0.005 < noise.std() < 0.02 and abs(noise.mean()) < 0.005  # the noise is there, of its size


def test_the_differentiator_is_fed_the_measured_position_and_feeds_the_controller(tmp_path, cache):
    log = _log(tmp_path, cache, controller__velocity="differentiated", controller__velocity_filter="0ms",
               plant__encoder_resolution=1e-4, latency__sensor="1ms", latency__initial="first")
    t, q_seen, dq_seen = _seen(log)
    q_m = log.signal("/plant/q_m").fields["data"]
    q_in = _delayed(t, t, q_m, MS, q_m[0])  # what the differentiator receives
    expected = np.zeros_like(q_in)
    expected[1:] = np.diff(q_in, axis=0) / 1e-3  # T_f = 0: the backward difference, 0 before two samples
    assert np.allclose(dq_seen, expected, atol=1e-9, rtol=0)
    assert np.allclose(q_seen, q_in, atol=1e-14, rtol=0)


def test_a_controller_period_holds_its_torque_between_its_samples(tmp_path, cache):
    log = _log(tmp_path, cache, controller__period="2ms")
    cmd = log.signal("/controller/tau")
    assert np.array_equal(cmd.t_ns % (2 * MS), np.zeros(len(cmd.t_ns), dtype=np.int64))  # its own instants
    applied = log.signal("/joint_states")
    held = _delayed(applied.t_ns, cmd.t_ns, cmd.fields["effort"], 0, None)
    assert np.allclose(applied.fields["effort"], np.array(list(held)), atol=0, rtol=0)


@pytest.mark.parametrize("sensor_ns", [0, 2 * MS])
def test_craigs_law_adapts_with_the_plants_acceleration_delayed_by_the_sensor_latency(tmp_path, cache, sensor_ns):
    """[14.84] with measured accelerations: each update of chi_hat is h F^-1 Phi(q, dq, ddq)^T
    A_hat^-1 b^T P x with ddq the plant's true acceleration under the applied torque, L earlier
    (recomputed here by pinocchio's ABA from the logged q, dq, applied torque: no friction), and
    P solved here."""
    import pinocchio as pin

    from mocosim.controllers.model import RobotModel
    from mocosim.controllers.robots import robot_spec

    doc = {"name": "craig", "robot": "planar2", "period": "1ms", "duration": 0.02, "plant": {"q0": [0.3, 0.5],
           "friction": 0}, "controller": {"law": "adaptive_computed_torque", "omega": 10, "gamma": 0.5,
           "model": {"param_error": -0.2}}, "trajectory": TRACK,
           "latency": {"sensor": f"{sensor_ns}ns", "initial": "first"}, "checks": {"converges": False}}
    sc = Scenario(doc, "<wiring>")
    conns = {c.dst: c for c in sc.to_system(cache).connections}
    assert conns["controller.ddq"].src == "plant.ddq" and conns["controller.ddq"].latency_ns == sensor_ns
    log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    assert res.completed
    log = read_log(log)
    m = RobotModel(robot_spec("planar2"))
    js = log.signal("/joint_states")
    q, dq, tau = js.fields["position"], js.fields["velocity"], js.fields["effort"]
    ddq = np.array([pin.aba(m.model, m.data, a, b, c) for a, b, c in zip(q, dq, tau)])
    t, q_seen, dq_seen = _seen(log)
    ddq_seen = _delayed(t, js.t_ns, ddq, sensor_ns, ddq[0])  # `first`: the first value sent, from t = 0
    e, de = log.signal("/controller/error").fields["position"], log.signal("/controller/error").fields["velocity"]
    chi = log.signal("/controller/chi_hat").fields["data"]
    kp, kd = 100.0, 20.0
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    P = np.linalg.solve(np.kron(np.eye(2), a.T) + np.kron(a.T, np.eye(2)), -np.eye(2).reshape(-1)).reshape(2, 2)
    z = np.zeros(2)
    for k in range(len(t) - 1):
        bPx = P[1, 0] * e[k] + P[1, 1] * de[k]
        A_hat = np.column_stack([(m.regressor(q_seen[k], z, v) - m.regressor(q_seen[k], z, z)) @ chi[k]
                                 for v in np.eye(2)])
        Y = m.regressor(q_seen[k], dq_seen[k], ddq_seen[k])  # the 14 n layout (tested against pinocchio)
        expect = 1e-3 * 0.5 * Y.T @ np.linalg.solve(A_hat, bPx)
        assert np.allclose(chi[k + 1] - chi[k], expect, rtol=1e-7, atol=1e-14), k
    assert np.abs(np.diff(chi, axis=0)).max() > 0


def test_expansion_builds_nothing_and_the_builder_says_when_native_falls_back(tmp_path, cache, monkeypatch):
    """Scenario.expand is the wiring alone (BlockSources, no FMU built, no output); building is
    fmus/build.py's, and a native unit (backend: auto) that is missing falls back with one notice
    (a build of blocks.cpp that implements computed torque alone stands in for a missing twin)."""
    import mocosim.fmus.native as native
    from mocosim.pipeline.cosim.system import BlockSource, build_fmus

    monkeypatch.setattr(native, "NATIVE_BLOCKS", {"law": ("computed_torque",), "trajectory": ("sines",)})
    doc = {"name": "wiring", "robot": "planar2", "period": "1ms", "duration": 0.01,
           "controller": {"law": "adaptive_slotine_li"},
           "trajectory": TRACK, "plant": {"q0": [0.3, 0.5], "backend": "python"}}
    system = Scenario(doc, "<wiring>").expand()
    assert all(isinstance(u.fmu, BlockSource) for u in system.units)
    assert {u.name: (u.fmu.cls.name, u.fmu.backend) for u in system.units} == {
        "plant": ("rigid", "python"), "trajectory": ("sines", "auto"), "controller": ("adaptive_slotine_li", "auto")}
    assert system.units[2].values["Lambda"] == [20.0, 20.0]  # the resolved parameters, as FMU values
    notices = []
    built = build_fmus(system, cache, notify=notices.append)
    assert all(u.fmu.is_file() and u.fmu.suffix == ".fmu" for u in built.units)
    assert len(notices) == 1 and notices[0].startswith(
        "notice: native controller unavailable (law 'adaptive_slotine_li' has no native implementation (native: "
        "computed_torque)); using the Python one")
    assert [u.values for u in built.units] == [u.values for u in system.units]
