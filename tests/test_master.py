"""The master's sampling, latency and ordering semantics, exactly, on units with known answers."""
import numpy as np
import pytest

import units
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.cosim.master import Master, Observer, exit_code
from mocosim.pipeline.cosim.system import Connection, System, Unit

pytestmark = pytest.mark.usefixtures("both_loops")  # the compiled loop and the Python one

MS = 1_000_000


class Trace(Observer):
    """Collects every evaluated output: trace[(unit, name)] = list of (t_ns, value)."""

    def __init__(self):
        self.data = {}

    def on_outputs(self, t_ns, unit, names, values):
        for n, v in zip(names, values):
            self.data.setdefault((unit, n), []).append((t_ns, float(v)))

    def series(self, unit, name):
        a = np.array(self.data[(unit, name)])
        return a[:, 0].astype(np.int64), a[:, 1]


def fmu(cache, cls):
    return build_block_fmu(cls, None, cache)


def run(cache, units_, conns, period=MS, duration=10 * MS, record=()):
    trace = Trace()
    m = Master(System(period, duration, tuple(units_), tuple(conns), tuple(record)), cache)
    res = m.run([trace])
    return res, trace


def test_pass_through_chain_has_no_delay_at_latency_zero(cache):
    us = [Unit("clock", fmu(cache, units.Clock)), Unit("a", fmu(cache, units.Pass)),
          Unit("b", fmu(cache, units.Pass)), Unit("c", fmu(cache, units.Pass))]
    # declared out of order on purpose: the master orders by dependencies
    conns = [Connection("b.y", "c.u"), Connection("a.y", "b.u"), Connection("clock.y", "a.u")]
    res, tr = run(cache, us, conns, record=("c.y",))
    assert res.completed
    t, y = tr.series("c", "y")
    assert np.allclose(y, t * 1e-9, atol=1e-15, rtol=0)  # c sees the clock at the same instant


@pytest.mark.parametrize("k", [1, 3])
def test_whole_period_latency_is_a_delay_line(cache, k):
    us = [Unit("clock", fmu(cache, units.Clock)), Unit("a", fmu(cache, units.Pass), {"u": -1.0})]
    res, tr = run(cache, us, [Connection("clock.y", "a.u", latency_ns=k * MS)], record=("a.y",))
    t, y = tr.series("a", "y")
    expected = np.where(t >= k * MS, (t - k * MS) * 1e-9, -1.0)  # start value before the first arrival
    assert np.allclose(y, expected, atol=1e-15, rtol=0)


def test_initial_first_and_number(cache):
    us = [Unit("clock", fmu(cache, units.Clock)), Unit("a", fmu(cache, units.Pass)),
          Unit("b", fmu(cache, units.Pass))]
    conns = [Connection("clock.y", "a.u", 2 * MS, "first"), Connection("clock.y", "b.u", 2 * MS, 7.5)]
    _, tr = run(cache, us, conns, record=("a.y", "b.y"))
    t, ya = tr.series("a", "y")
    _, yb = tr.series("b", "y")
    assert np.array_equal(ya[:2], [0.0, 0.0]) and ya[2] == 0.0 and ya[3] == pytest.approx(1e-3, abs=0)
    assert np.array_equal(yb[:2], [7.5, 7.5]) and yb[2] == 0.0


def test_fractional_latency_splits_the_receivers_step(cache):
    """A unit step at 2 ms through 0.5 ms latency into an integrator: x(t) = max(0, t - 2.5 ms)."""
    us = [Unit("step", fmu(cache, units.Step), {"t_step": 0.002}), Unit("int", fmu(cache, units.Integrator))]
    _, tr = run(cache, us, [Connection("step.y", "int.u", latency_ns=MS // 2)], record=("int.y",))
    t, x = tr.series("int", "y")
    assert np.allclose(x, np.maximum(0.0, t * 1e-9 - 0.0025), atol=1e-15, rtol=0)
    _, tr = run(cache, us, [Connection("step.y", "int.u", latency_ns=1_700_000)], record=("int.y",))
    t, x = tr.series("int", "y")
    assert np.allclose(x, np.maximum(0.0, t * 1e-9 - 0.0037), atol=1e-15, rtol=0)


def _discrete_pd(kp, kd, h, K, delay, initial="start"):
    """Exact sampled-data double integrator under PD with ZOH and `delay` samples of delay,
    from rest at x = 1. Before the first command arrives the plant holds its start value 0
    ("start"), the first command u_0 = -kp ("first"), or the given number."""
    x, v = 1.0, 0.0
    u0 = -kp * x - kd * v
    hold = {"start": 0.0, "first": u0}.get(initial, initial)
    us = [hold] * delay
    xs, applied = [], []
    for _ in range(K + 1):
        xs.append(x)
        us.append(-kp * x - kd * v)
        u = us.pop(0)
        applied.append(u)
        x, v = x + v * h + 0.5 * u * h * h, v + u * h
    return np.array(xs), np.array(applied)


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_double_integrator_under_pd_matches_sampled_data_solution(cache, delay):
    us = [Unit("plant", fmu(cache, units.DoubleIntegrator)), Unit("ctrl", fmu(cache, units.PD))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", latency_ns=delay * MS)]
    res, tr = run(cache, us, conns, duration=200 * MS)
    _, x = tr.series("plant", "x")
    assert np.allclose(x, _discrete_pd(100.0, 20.0, 1e-3, 200, delay)[0], atol=1e-12, rtol=0)
    # and the continuous-time limit is approached at latency 0: x(t) = (1 + 10 t) e^{-10 t}
    if delay == 0:
        tt = np.arange(201) * 1e-3
        assert np.abs(x - (1 + 10 * tt) * np.exp(-10 * tt)).max() < 0.01


@pytest.mark.parametrize("initial", ["first", "start", 2.5])
@pytest.mark.parametrize("delay", [1, 2])
def test_initial_hold_of_a_delayed_command_from_rest(cache, delay, initial):
    """From rest, with 1 or 2 periods on the command: over [0, delay h] the plant holds what
    `initial` says, from the first instant on (the first step included), and the applied input
    it reports at t_0 is that value too."""
    us = [Unit("plant", fmu(cache, units.AppliedPlant)), Unit("ctrl", fmu(cache, units.PD))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", latency_ns=delay * MS, initial=initial)]
    res, tr = run(cache, us, conns, duration=50 * MS, record=("plant.u_applied",))
    assert res.completed
    x_ref, u_ref = _discrete_pd(100.0, 20.0, 1e-3, 50, delay, initial)
    _, x = tr.series("plant", "x")
    _, ua = tr.series("plant", "u_applied")
    assert np.allclose(x, x_ref, atol=1e-12, rtol=0)
    assert np.allclose(ua, u_ref, atol=1e-12, rtol=0)
    if initial == "first":  # the start-up bump is gone: the first step moves the plant at once
        assert x[1] == pytest.approx(1.0 - 0.5 * 100.0 * 1e-6, abs=1e-15)


def test_multirate_controller_holds_between_its_samples(cache):
    us = [Unit("plant", fmu(cache, units.DoubleIntegrator)), Unit("ctrl", fmu(cache, units.PD), period_ns=2 * MS)]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"), Connection("ctrl.u", "plant.u")]
    _, tr = run(cache, us, conns, duration=20 * MS)
    t, u = tr.series("ctrl", "u")
    assert np.array_equal(t, np.arange(0, 21, 2) * MS)  # evaluated at its own instants only
    _, x = tr.series("plant", "x")
    ref = _discrete_pd(100.0, 20.0, 2e-3, 10, 0)[0]
    assert np.allclose(x[::2], ref, atol=1e-12)


def test_zero_latency_feedthrough_loop_is_named(cache):
    us = [Unit("a", fmu(cache, units.Pass)), Unit("b", fmu(cache, units.Pass))]
    with pytest.raises(UserError, match=r"loop: (a\.y -> b\.y -> a\.y|b\.y -> a\.y -> b\.y)"):
        Master(System(MS, 10 * MS, tuple(us), (Connection("a.y", "b.u"), Connection("b.y", "a.u"))), cache)
    # latency on one connection breaks the loop
    m = Master(System(MS, 10 * MS, tuple(us), (Connection("a.y", "b.u"), Connection("b.y", "a.u", MS))), cache)
    assert m.run().completed


def test_the_loop_named_is_the_cycle_alone(cache):
    """A unit fed by the loop (and listed first) is not part of it; a unit fed by itself is a
    loop of one."""
    us = [Unit("d", fmu(cache, units.Pass)), Unit("a", fmu(cache, units.Pass)), Unit("b", fmu(cache, units.Pass))]
    conns = (Connection("a.y", "b.u"), Connection("b.y", "a.u"), Connection("a.y", "d.u"))
    with pytest.raises(UserError) as err:  # (d.y recorded: an output the master must order, after the loop)
        Master(System(MS, 10 * MS, tuple(us), conns, ("d.y",)), cache)
    assert err.value.detail == ("zero-latency feedthrough loop: a.y -> b.y -> a.y; add latency to one of its "
                                "connections")
    with pytest.raises(UserError) as err:
        Master(System(MS, 10 * MS, (us[0],), (Connection("d.y", "d.u"),)), cache)
    assert err.value.detail.startswith("zero-latency feedthrough loop: d.y -> d.y;")


def test_unknown_variable_names_close_ones(cache):
    us = [Unit("clock", fmu(cache, units.Clock)), Unit("a", fmu(cache, units.Pass))]
    with pytest.raises(UserError, match=r"no variable 'uu'.*did you mean 'u'"):
        Master(System(MS, 10 * MS, tuple(us), (Connection("clock.y", "a.uu"),)), cache)


@pytest.mark.parametrize("mode, what, t_end, last_seen", [
    (1, "injected fault", 5, 5),       # the step from 5 ms raises: outputs at 5 ms were read
    (2, "non-finite output", 5, 4),    # the output at 5 ms is NaN: never handed to observers
    (3, "diverged: |y| = 1161", 9, 9),  # x <- 10 x + 1 from 5 ms: 1161 > 1e3 at 9 ms
    (4, "diverged: |y| = 1061", 9, 9),  # x <- 10 x - 1: -1061, below -1e3 at 9 ms (both bounds)
])
def test_a_fault_ends_the_run_early_and_keeps_the_outputs(cache, mode, what, t_end, last_seen):
    us = [Unit("clock", fmu(cache, units.Clock)),
          Unit("f", fmu(cache, units.Faulty), {"t_fault": 0.005, "mode": mode})]
    trace = Trace()
    m = Master(System(MS, 20 * MS, tuple(us), (Connection("clock.y", "f.u"),), ("f.y",)), cache,
               guards={"f.y": 1e3})
    res = m.run([trace])
    assert res.status == "ended_early" and what in res.reason
    assert res.unit == "f"
    assert res.t_end_ns == t_end * MS
    t, _ = trace.series("f", "y")
    assert t[0] == 0 and t[-1] == last_seen * MS  # the outputs up to the fault were observed


def test_delay_margin_formula_against_the_exact_sampled_loop():
    from mocosim.pipeline.validation.margins import delay_margin_omega, sampled_stable

    h = 1e-3
    for omega in (20.0, 50.0, 100.0):
        predicted = delay_margin_omega(omega, 1.0, h)  # seconds of delay beyond the ZOH
        Kp, Kd = omega ** 2, 2 * omega
        first_unstable = next(d for d in range(1, 200) if not sampled_stable(Kp, Kd, h, d))
        assert abs(first_unstable * h - predicted) <= 1.5 * h, (omega, first_unstable, predicted)
    assert abs(delay_margin_omega(1.0) - 0.6475) < 1e-3  # PM / w_c for xi = 1


def test_jacobi_coupling_adds_one_sample_on_feedthrough_paths(cache):
    """Jacobi: every output is read before any input of the instant is set, so the PD's torque
    acts one sample late: the exact sampled loop with one sample of delay."""
    us = [Unit("plant", fmu(cache, units.DoubleIntegrator)), Unit("ctrl", fmu(cache, units.PD))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"), Connection("ctrl.u", "plant.u")]
    trace = Trace()
    m = Master(System(MS, 200 * MS, tuple(us), tuple(conns), coupling="jacobi"), cache)
    assert m.run([trace]).completed
    _, x = trace.series("plant", "x")
    assert np.allclose(x, _discrete_pd(100.0, 20.0, 1e-3, 200, 1)[0], atol=1e-12)
    # and a feedthrough loop is no loop under Jacobi
    a, b = Unit("a", fmu(cache, units.Pass)), Unit("b", fmu(cache, units.Pass))
    assert Master(System(MS, 5 * MS, (a, b), (Connection("a.y", "b.u"), Connection("b.y", "a.u")),
                         coupling="jacobi"), cache).run().completed


NATIVE = ["plant.backend=native", "controller.backend=native", "trajectory.backend=native"]


@pytest.mark.parametrize("scenario, sets", [
    ("planar2_adaptive_slotine_li.yaml", []), ("puma560_pd_differentiated.yaml", []), ("ur5_task_joint_pid.yaml", []),
    ("panda_computed_torque.yaml", NATIVE + ["controller.Ki=50"]),  # native units' states (the integral of e)
    # checkpointed before the first arrival: the lines' held first values (`first`) and what is in flight
    ("planar2_adaptive_slotine_li.yaml", ["latency.sensor=450ms", "latency.initial=first", "duration=0.5"]),
    # timed lines: the streams' states (the sensor's one message into the controller and the differentiator)
    ("puma560_pd_differentiated.yaml", ["latency.actuator={dist: uniform, low: 0.5ms, high: 3ms}",
                                        "latency.sensor={dist: normal, low: 0.2ms, high: 2ms, mean: 0.8ms, std: 0.3ms}",
                                        "latency.loss.actuator=0.05", "latency.loss.sensor={model: gilbert, p: 0.02, "
                                        "r: 0.5}", "latency.seed=3"]),
])
def test_checkpoint_and_resume_continue_bit_identically(tmp_path, cache, scenario, sets):
    """FMU state get/set/serialize of every unit (plant, trajectory with its IK warm start,
    integrators, parameter estimates, the differentiator) plus the connections' queues."""
    from pathlib import Path as P

    from mocosim.pipeline.scenario.expand import Scenario

    sc = Scenario.load(P(__file__).resolve().parent.parent / "scenarios" / scenario,
                       ["duration=0.6", "latency.actuator=1.5ms"] + sets)
    system = sc.to_system(cache)
    full = Trace()
    ck = tmp_path / "ck.json"
    m = Master(system, cache, checkpoint_every_ns=400 * MS, checkpoint_path=ck)
    assert m.run([full]).completed
    import json
    saved = json.loads(ck.read_text())
    assert saved["k"] == 400
    rest = Trace()
    assert Master(system, cache, resume=saved).run([rest]).completed
    for key, series in rest.data.items():
        tail = [(t, v) for t, v in full.data[key] if t >= 400 * MS]
        assert series == tail, key  # bit-identical continuation


def test_a_checkpoint_of_another_scenario_is_refused_by_key(tmp_path, cache):
    """--resume with a checkpoint whose period, units or lines differ: exit-2 material (UserError
    naming --resume), whichever of the three differs."""
    import json
    from pathlib import Path as P

    from mocosim.pipeline.scenario.expand import Scenario

    path = P(__file__).resolve().parent.parent / "scenarios" / "planar2_adaptive_slotine_li.yaml"
    system = Scenario.load(path, ["duration=0.05", "latency.actuator=2ms"]).to_system(cache)
    ck = tmp_path / "ck.json"
    assert Master(system, cache, checkpoint_every_ns=20 * MS, checkpoint_path=ck).run().completed
    saved = json.loads(ck.read_text())
    assert Master(system, cache, resume=saved).run().completed
    one_unit = dict(list(saved["units"].items())[:1])
    for change in ({"period_ns": 2 * MS}, {"units": one_unit}, {"lines": saved["lines"][:1]}):
        with pytest.raises(UserError) as err:
            Master(system, cache, resume={**saved, **change}).run()
        assert err.value.detail == "the checkpoint does not belong to this scenario" and err.value.key == "--resume"


def test_exit_codes_by_the_shell_convention():
    """0 completed, 1 ended early, 128 + n for a run a signal n interrupted (Ctrl-C when none is named)."""
    import signal

    from mocosim.pipeline.cosim.master import RunResult, exit_code

    assert exit_code(RunResult("completed", 0, 0)) == 0
    assert exit_code(RunResult("ended_early", 0, 0, reason="diverged")) == 1
    assert exit_code(RunResult("interrupted", 0, 0, signal=int(signal.SIGTERM))) == 143
    assert exit_code(RunResult("interrupted", 0, 0, signal=int(signal.SIGHUP))) == 129
    assert exit_code(RunResult("interrupted", 0, 0)) == 130


def test_a_checkpoint_whose_contents_do_not_fit_is_refused_before_anything_is_restored(tmp_path, cache):
    """A state that is not strict base64, an input vector one element long or short, a value that
    is not a number, a value in flight or a held value of the wrong width: the same UserError
    naming --resume (not a fault of a unit later, not a silent reshape)."""
    import copy
    import json
    from pathlib import Path as P

    from mocosim.pipeline.scenario.expand import Scenario

    path = P(__file__).resolve().parent.parent / "scenarios" / "planar2_adaptive_slotine_li.yaml"
    system = Scenario.load(path, ["duration=0.05", "latency.actuator=2.5ms", "latency.initial=first"]).to_system(cache)
    ck = tmp_path / "ck.json"
    assert Master(system, cache, checkpoint_every_ns=20 * MS, checkpoint_path=ck).run().completed
    saved = json.loads(ck.read_text())
    k = next(i for i, ln in enumerate(saved["lines"]) if ln["queue"])  # the delayed torque line
    assert saved["lines"][k]["current"] is not None

    def edited(change):
        doc = copy.deepcopy(saved)
        change(doc)
        return doc

    unit = next(iter(saved["units"]))
    cases = [
        lambda d: d["units"].__setitem__(unit, d["units"][unit][:-4] + "*!?#"),   # not base64 (validate=True)
        lambda d: d["inputs"][0].append(0.0),
        lambda d: d["inputs"][0].pop(),
        lambda d: d["inputs"][0].__setitem__(0, "x"),
        lambda d: d["lines"][k]["queue"][0][2].append(1.0),
        lambda d: d["lines"][k]["queue"][0][2].__setitem__(0, "x"),
        lambda d: d["lines"][k]["current"].append(1.0),
        lambda d: d["lines"][k]["current"].__setitem__(0, "x"),
    ]
    for n, change in enumerate(cases):
        with pytest.raises(UserError) as err:
            Master(system, cache, resume=edited(change)).run()
        assert (err.value.key, err.value.detail) == (
            "--resume", "the checkpoint's states, inputs or connections do not fit this scenario"), n
    assert Master(system, cache, resume=saved).run().completed  # the checkpoint as written resumes


def test_the_resume_step_is_checked_at_its_edges(tmp_path, cache):
    """A checkpoint's step k must lie in [0, K) with t = t0 + k h, its units a mapping, its lines
    and inputs lists (one input vector per unit): k = 0 and k = K - 1 are steps to resume at,
    k = -1 and k = K are not; anything else is the same UserError naming --resume."""
    import json
    from pathlib import Path as P

    from mocosim.pipeline.scenario.expand import Scenario

    path = P(__file__).resolve().parent.parent / "scenarios" / "planar2_adaptive_slotine_li.yaml"
    system = Scenario.load(path, ["duration=0.05"]).to_system(cache)
    ck = tmp_path / "ck.json"
    assert Master(system, cache, checkpoint_every_ns=20 * MS, checkpoint_path=ck).run().completed
    saved = json.loads(ck.read_text())
    K = 50
    for k in (0, 1, K - 1):
        m = Master(system, cache, resume={**saved, "k": k, "t_ns": k * MS})
        assert m._checked_resume(K, MS, 0) == k
    message = f"not a checkpoint of this run (its step must be in [0, {K}) at t = t0 + k h, with every unit's state)"
    assert saved["format"] == 1
    bad = [{"format": 2}, {"k": -1, "t_ns": -MS}, {"k": K, "t_ns": K * MS}, {"t_ns": saved["t_ns"] + 1}, {"units": []},
           {"lines": {}}, {"inputs": {}}, {"inputs": saved["inputs"][:-1]}, {"k": None}]
    for change in bad:
        m = Master(system, cache, resume={**saved, **change})
        with pytest.raises(UserError) as err:
            m._checked_resume(K, MS, 0)
        assert (err.value.key, err.value.detail) == ("--resume", message), change
    m = Master(system, cache, resume={kk: v for kk, v in saved.items() if kk != "inputs"})
    with pytest.raises(UserError, match=r"not a checkpoint of this run"):
        m._checked_resume(K, MS, 0)


def test_an_unconnected_input_keeps_its_value_across_a_resume(tmp_path, cache):
    """An input no connection feeds holds the value it was given across a resume: the master
    holds no buffer for it (the checkpoint's inputs are the connected ones), the unit's own
    serialized state carries it."""
    import json

    us = (Unit("a", fmu(cache, units.Pass), {"u": 2.5}),)
    system = System(MS, 10 * MS, us, (), ("a.y",))
    ck = tmp_path / "ck.json"
    full = Trace()
    assert Master(system, cache, checkpoint_every_ns=5 * MS, checkpoint_path=ck).run([full]).completed
    saved = json.loads(ck.read_text())
    assert saved["inputs"] == [[]]
    rest = Trace()
    assert Master(system, cache, resume=saved).run([rest]).completed
    assert rest.series("a", "y")[1].tolist() == [2.5] * 6


def test_the_systems_times_are_checked_before_any_fmu_runs(cache):
    """A System from the API (not a scenario, which checks them itself): period > 0, duration >= 0
    and a whole number of periods, each unit's period a multiple of the base one; each a UserError
    naming its key."""
    u = (Unit("a", fmu(cache, units.Pass)),)
    for system, key, detail in (
            (System(0, MS, u, ()), "period", "must be > 0"),
            (System(MS, -MS, u, ()), "duration", "must be >= 0"),
            (System(MS, 2 * MS, (Unit("a", fmu(cache, units.Pass), period_ns=1_500_000),), ()), "units.a.period",
             "period 1500000 ns of unit 'a' is not a multiple of the base period 1000000 ns")):
        with pytest.raises(UserError) as err:
            Master(system, cache)
        assert (err.value.key, err.value.detail) == (key, detail)
    m = Master(System(MS, 2_500_000, u, ()), cache)
    with pytest.raises(UserError) as err:
        m.run()
    assert (err.value.key, err.value.detail) == ("duration", "duration 2500000 ns is not a multiple of the period "
                                                             "1000000 ns")


# ---- how a run ends: each way, with its status, reason, instant and signal ---------------------------------------
class _At(Observer):
    """Does `act()` when the instant t_ns is observed."""

    def __init__(self, t_ns, act):
        self.t_ns, self.act = t_ns, act

    def on_instant(self, t_ns):
        if t_ns == self.t_ns:
            self.act()


def _clock_run(cache, observers, **kw):
    system = System(MS, 10 * MS, (Unit("clock", fmu(cache, units.Clock)),), (), ("clock.y",))
    return Master(system, cache, **kw).run(observers)


@pytest.mark.parametrize("signum, reason", [("SIGINT", "interrupted by the user"),
                                            ("SIGTERM", "interrupted by SIGTERM"),
                                            ("SIGHUP", "interrupted by SIGHUP")])
def test_a_signal_ends_the_run_at_the_next_step_boundary(cache, signum, reason):
    """The signal arrives while instant 4 ms is observed: the step from 4 ms is made (no FMU call
    cut in half), then the run ends as interrupted at 4 ms, the signal named."""
    import os
    import signal

    sig = getattr(signal, signum)
    res = _clock_run(cache, [_At(4 * MS, lambda: os.kill(os.getpid(), sig))])
    assert (res.status, res.reason, res.signal, res.t_end_ns, res.steps) == ("interrupted", reason, int(sig), 4 * MS, 5)
    assert signal.getsignal(sig) is not None and 0 < res.wall_s < 60  # the handler restored; wall time measured


def test_a_keyboard_interrupt_without_a_signal_is_the_users(cache):
    def interrupt():
        raise KeyboardInterrupt

    res = _clock_run(cache, [_At(3 * MS, interrupt)])
    assert (res.status, res.reason, res.signal, res.t_end_ns) == ("interrupted", "interrupted by the user",
                                                                  2, 3 * MS)


def test_a_bug_in_mocosims_own_code_is_an_internal_error_not_a_fault_of_the_run(cache):
    """An exception in mocosim's code during a run (here an observer's) ends that run at that instant
    as an internal error, exit 70 (EX_SOFTWARE), with the traceback kept: not `ended_early` (exit 1),
    which is a fault of the run (a divergence, an FMU's error)."""
    def fault():
        raise ValueError("boom")

    ended = []

    class End(Observer):
        def on_end(self, result):
            ended.append(result.status)

    res = _clock_run(cache, [End(), _At(3 * MS, fault)])
    assert (res.status, res.reason, res.t_end_ns, res.steps) == ("internal_error", "internal error: ValueError: boom",
                                                                 3 * MS, 3)
    assert ended == ["internal_error"] and 0 < res.wall_s < 60
    assert exit_code(res) == 70 and 'raise ValueError("boom")' in res.traceback


def test_the_wall_clock_limit_ends_the_run_after_the_first_step(cache):
    res = _clock_run(cache, [], wall_limit_s=1e-12)
    assert (res.status, res.reason, res.t_end_ns, res.steps) == (
        "ended_early", "t = 0.001 s: wall-clock limit of 1e-12 s exceeded", MS, 1)


def test_every_unit_is_instantiated_with_the_runs_start_and_stop_time(cache, monkeypatch):
    """FMI: the experiment's start and stop time are the run's (t0 and t0 + duration, seconds),
    so a unit that checks its clock or its stop time sees the run's own."""
    from mocosim.pipeline.cosim import fmi

    seen = []
    real = fmi.FmuInstance.instantiate

    def spy(self, start, stop, values, **kw):
        seen.append((self.name, start, stop))
        return real(self, start, stop, values, **kw)

    monkeypatch.setattr(fmi.FmuInstance, "instantiate", spy)
    system = System(MS, 10 * MS, (Unit("clock", fmu(cache, units.Clock)), Unit("a", fmu(cache, units.Pass))),
                    (Connection("clock.y", "a.u"),), ("a.y",), start_ns=2_000_000_000)
    trace = Trace()
    assert Master(system, cache).run([trace]).completed
    stop = 2_010_000_000 * 1e-9  # ns to s as everywhere: the product with 1e-9
    assert seen == [("clock", 2.0, stop), ("a", 2.0, stop)]
    t, y = trace.series("a", "y")
    assert t[0] == 2_000_000_000 and t[-1] == 2_010_000_000 and np.allclose(y, t * 1e-9, rtol=0, atol=1e-12)


def _faulty(cache, mode, t_fault=0.005, guards=None, start_ns=0):
    system = System(MS, 20 * MS, (Unit("f", fmu(cache, units.Faulty), {"t_fault": t_fault, "mode": mode}),), (),
                    ("f.y",), start_ns=start_ns)
    return Master(system, cache, guards=guards).run()



def test_a_failed_get_and_a_non_finite_output_name_the_unit_the_variable_and_the_instant(cache):
    res = _faulty(cache, 5)
    assert (res.status, res.unit, res.t_end_ns, res.steps) == ("ended_early", "f", 5 * MS, 5)
    assert res.reason.startswith("unit 'f', t = 0.005 s: fmi2GetReal returned fatal (")  # pythonfmu: fatal
    assert "injected fault in the output" in res.reason
    res = _faulty(cache, 2)
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "f", "y", 5 * MS)
    assert res.reason == "unit 'f', variable 'y', t = 0.005 s: non-finite output"
    res = _faulty(cache, 2, t_fault=0.0, start_ns=2_000_000_000)  # at the first instant: no step made
    assert (res.status, res.t_end_ns, res.steps) == ("ended_early", 2_000_000_000, 0)


@pytest.mark.parametrize("mode, sign", [(3, 1.0), (4, -1.0)])
def test_a_guard_ends_the_run_when_its_bound_is_passed_not_reached(cache, mode, sign):
    """|y| equal to the bound passes; the next value (11.5 or -10.5, beyond it) ends the run at
    its instant, either way of running away. y: 0.005 at 5 ms, then 10 y +- 1 per step."""
    bound = abs(0.005 * 10 + sign)  # the value at 6 ms, to the last bit
    res = _faulty(cache, mode, guards={"f.y": bound})
    assert (res.status, res.unit, res.variable, res.t_end_ns) == ("ended_early", "f", "y", 7 * MS)
    value = abs((0.005 * 10 + sign) * 10 + sign)
    assert res.reason == f"unit 'f', variable 'y', t = 0.007 s: diverged: |y| = {value:.6g} > {bound:g}"


def test_the_masters_own_checks_of_a_system(cache):
    clock = Unit("clock", fmu(cache, units.Clock))
    res = Master(System(1, 10, (clock,), (), ("clock.y",)), cache).run()  # a 1 ns period is a period
    assert res.completed and (res.t_end_ns, res.steps) == (10, 10)
    res = Master(System(MS, 0, (clock,), (), ("clock.y",)), cache).run()  # a zero duration: the start instant only
    assert res.completed and (res.t_end_ns, res.steps) == (0, 0)
    for system, key, detail in [
        (System(0, MS, (clock,), ()), "period", None),
        (System(MS, -MS, (clock,), ()), "duration", None),
        (System(MS, MS, (clock,), (), coupling="parallel"), "coupling", "expected 'gauss-seidel' or 'jacobi', got "
                                                                         "'parallel'"),
        (System(MS, MS, (clock, clock), ()), "units", "unit names must be unique")]:
        with pytest.raises(UserError) as info:
            Master(system, cache)
        assert info.value.key == key and (detail is None or info.value.detail == detail)


def test_a_state_a_unit_refuses_is_the_checkpoints_fault_naming_the_unit(monkeypatch):
    """restore: when a unit refuses the state it is handed (its deSerialize/setFMUstate fails), a
    UserError naming --resume, the unit and the unit's reason (a crafted or foreign checkpoint,
    not a fault of the run); the first unit's refusal stops the restore."""
    import base64

    from mocosim.pipeline.cosim import checkpoint
    from mocosim.pipeline.errors import RunError

    seen = []

    def refuse(inst, state):
        seen.append(inst)
        raise RunError("deSerializeFMUstate returned error", unit=inst)
    monkeypatch.setattr(checkpoint, "set_state", refuse)

    class U:
        def __init__(self, name):
            self.name = name
    units = [U("plant"), U("controller")]
    ck = {"period_ns": 1_000_000, "units": {u.name: base64.b64encode(b"x").decode() for u in units},
          "inputs": [], "lines": []}
    with pytest.raises(UserError) as err:
        checkpoint.restore(ck, 1_000_000, units, ["plant", "controller"], [], [])
    assert err.value.key == "--resume" and err.value.file is None
    assert err.value.detail == ("the checkpoint's state of unit plant is refused by the unit: "
                                "deSerializeFMUstate returned error")
    assert seen == ["plant"]


def test_a_slow_unit_first_in_order_does_not_stop_the_fast_ones_being_read(cache):
    """A 2 ms clock declared before a 1 ms clock: at the odd milliseconds the slow one is not due,
    and the fast one is still read at every instant (y = t exactly), the slow one every other."""
    us = [Unit("slow", fmu(cache, units.Clock), period_ns=2 * MS), Unit("fast", fmu(cache, units.Clock))]
    res, tr = run(cache, us, [], record=("slow.y", "fast.y"))
    assert res.completed
    t, y = tr.series("fast", "y")
    assert t.tolist() == [k * MS for k in range(11)] and np.allclose(y, t * 1e-9, atol=1e-15, rtol=0)
    ts, ys = tr.series("slow", "y")
    assert ts.tolist() == [k * MS for k in range(0, 11, 2)] and np.allclose(ys, ts * 1e-9, atol=1e-15, rtol=0)


def test_a_checkpoint_whose_values_or_queued_samples_cannot_be_is_refused():
    """restore refuses, before changing anything, a checkpoint with a value that is not finite (an
    input, a held value, a queued sample) or a queued sample that arrives before its instant or was
    sent after it (both at the instant itself are fine); without t_ns the instant is 0."""
    from types import SimpleNamespace

    import numpy as np

    from mocosim.pipeline.cosim.checkpoint import restore
    from mocosim.pipeline.errors import UserError

    units = [SimpleNamespace(name="u")]
    bufs = [SimpleNamespace(values=np.zeros(2))]
    lines = [SimpleNamespace(dst_slots=[0])]

    def ck(inputs=(1.0, 2.0), current=(0.5,), queue=((5, 5, (0.1,)),), t=5, **kw):
        out = {"period_ns": 1, "units": {"u": ""}, "inputs": [list(inputs)],
               "lines": [{"queue": [list(q) for q in queue], "current": None if current is None else list(current)}]}
        return {**out, **({} if t is None else {"t_ns": t}), **kw}

    def refused(c):
        with pytest.raises(UserError) as err:
            restore(c, 1, units, [object()], bufs, lines)
        assert err.value.key == "--resume" and err.value.detail == (
            "the checkpoint holds a value that is not finite, or a sample that arrives before or was sent after "
            "its instant")
        assert not bufs[0].values.any() and not hasattr(lines[0], "queue")  # nothing changed

    for bad in (ck(inputs=(1.0, float("nan"))), ck(current=(float("inf"),)), ck(queue=((5, 5, (float("nan"),)),)),
                ck(queue=((4, 4, (0.1,)),)), ck(queue=((6, 6, (0.1,)),)), ck(t=None, queue=((-1, -1, (0.1,)),)),
                ck(t=None, queue=((1, 1, (0.1,)),))):
        refused(bad)
    import mocosim.pipeline.cosim.checkpoint as cp

    for good in (ck(), ck(t=None, queue=((0, 0, (0.1,)),), current=None), ck(queue=((7, 3, (0.1,)),))):
        _, inputs, held = cp._decoded(good, units, bufs, lines)  # what passes goes on to the units' states
        assert cp._plausible(int(good.get("t_ns", 0)), inputs, held)
