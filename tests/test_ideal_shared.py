"""The ideal sampled loop shared between a process's validations (pipeline/validation/ideal.py
`shared`): the same result as the loop itself, computed once for the same model and arguments,
again for any change of what it is made from; bounded in memory; and, end to end, a latency
sweep's runs validated with one ideal loop and the verdicts of a process that computes each."""
from pathlib import Path

import numpy as np
import pytest

from mocosim.controllers.model import RobotModel
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.validation import ideal
from mocosim.pipeline.validation.reports import report_dict
from mocosim.pipeline.validation.validate import validate_log

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def counted(monkeypatch):
    """ideal.joint_loop counting its calls; the process's shared loops emptied."""
    monkeypatch.setattr(ideal, "_SHARED", type(ideal._SHARED)())
    calls = []
    loop = ideal.joint_loop

    def joint_loop(*args):
        calls.append(args)
        return loop(*args)

    monkeypatch.setattr(ideal, "joint_loop", joint_loop)
    return calls


def _args(n=2, k=40):
    h = 1e-3
    t = np.arange(k) * h
    q0, dq0 = np.linspace(0.2, 0.5, n), np.linspace(0.4, -0.7, n)
    w = np.linspace(3.0, -2.0, n)
    q_d, dq_d, ddq_d = (q0 + 0.2 * np.sin(np.outer(t, w)), 0.2 * w * np.cos(np.outer(t, w)),
                        -0.2 * w * w * np.sin(np.outer(t, w)))
    return [t, q0, dq0, q_d, dq_d, ddq_d, np.full(n, 400.0), np.full(n, 40.0), h / 4, 0.0]


def test_a_shared_loop_is_the_loop_computed_once_and_again_for_any_change(counted):
    model = RobotModel.load("planar2")
    args = _args()
    q, dq = ideal.shared(ideal.joint_loop, model, *args)
    fresh = ideal.joint_loop(model, *args)
    assert np.array_equal(q, fresh[0]) and np.array_equal(dq, fresh[1]) and len(counted) == 2
    again = ideal.shared(ideal.joint_loop, model.copy(), *[a.copy() if isinstance(a, np.ndarray) else a for a in args])
    assert again[0] is q and len(counted) == 2  # an equal model and equal arguments: not computed again
    with pytest.raises(ValueError):
        q[1, 0] = 0.0  # read-only: every caller sees the same arrays
    changes = {"payload": (model.with_payload(0.1), args)}
    for i, what in enumerate(["t", "q0", "dq0", "q_d", "dq_d", "ddq_d", "Kp", "Kd", "h_int", "v_eps"]):
        other = list(args)
        if isinstance(other[i], np.ndarray):
            other[i] = other[i].copy()
            other[i].flat[-1] += 1e-9 if what != "t" else 1e-6  # (the last sample: every loop moves by it)
        else:
            other[i] = other[i] * 0.5 if other[i] else 1e-3
        changes[what] = (model, other)
    for what, (m, a) in changes.items():
        n = len(counted)
        got = ideal.shared(ideal.joint_loop, m, *a)
        assert len(counted) == n + 1, what
        assert np.array_equal(got[0], ideal.joint_loop(m, *a)[0]), what


def test_what_a_process_keeps_of_its_loops_is_bounded(counted, monkeypatch):
    """The least recently used loops are dropped beyond SHARED_BYTES; one larger than it is not kept."""
    model = RobotModel.load("planar2")
    size = 2 * 40 * 2 * 8  # q and q' of 40 instants, 2 joints
    monkeypatch.setattr(ideal, "SHARED_BYTES", 2 * size)
    runs = []
    for k in range(3):
        a = _args()
        a[6] = np.full(2, 400.0 + k)
        runs.append(a)
        ideal.shared(ideal.joint_loop, model, *a)
    assert len(ideal._SHARED) == 2 and len(counted) == 3
    ideal.shared(ideal.joint_loop, model, *runs[2])  # kept
    ideal.shared(ideal.joint_loop, model, *runs[0])  # dropped: computed again
    assert len(counted) == 4
    big = _args(k=200)
    ideal.shared(ideal.joint_loop, model, *big)
    assert len(counted) == 5 and len(ideal._SHARED) == 2  # larger than the bound: not kept
    ideal.shared(ideal.joint_loop, model, *big)
    assert len(counted) == 6


def test_a_latency_sweeps_runs_share_one_ideal_loop_and_keep_their_verdicts(counted, tmp_path, cache):
    """Three runs of the shipped panda computed-torque scenario (its moving quintic) at 0, 2 and 4 ms
    of actuator latency, and one with a 20 % parameter error in the controller's belief: one ideal
    loop for the four (it leaves the latency and the belief out), another for a different gain; each
    report the one validated with nothing shared (the 4 ms run's error dynamics fails)."""
    sets = [["latency.actuator=0ms"], ["latency.actuator=2ms"], ["latency.actuator=4ms"],
            ["controller.model.param_error=0.2"], ["controller.omega=30"]]
    logs = []
    for k, s in enumerate(sets):
        sc = Scenario.load(ROOT / "scenarios/panda_computed_torque.yaml", ["duration=1.0", *s])
        logs.append(run_scenario(sc, log_path=tmp_path / f"r{k}.mcap", cache_dir=cache)[0])
    reports = [report_dict(validate_log(p)) for p in logs]
    assert len(counted) == 2
    for p, r in zip(logs, reports):
        ideal._SHARED.clear()
        assert report_dict(validate_log(p)) == r
    verdicts = [{c["check"]: c["verdict"] for c in r["checks"]} for r in reports]
    assert verdicts[0]["error_dynamics"] == "pass" and verdicts[2]["error_dynamics"] == "fail", verdicts


def test_the_digest_reads_every_part_of_a_tuple_argument_and_tells_none_from_a_tuple():
    """(task_loop's null-space argument: (Kn, Dn, q_rest) or None.)"""
    model = RobotModel.load("panda")
    q_rest = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # (the panda's rest posture)
    base = ideal._digest(ideal.task_loop, model, (1.0, (2.0, 3.0, q_rest)))
    moved = q_rest.copy()
    moved[6] = 1e-12
    assert ideal._digest(ideal.task_loop, model, (1.0, (2.0, 3.0, q_rest.copy()))) == base
    assert len({base, ideal._digest(ideal.task_loop, model, (1.0, (2.0, 3.0, moved))),
                ideal._digest(ideal.task_loop, model, (1.0, (2.0, 3.5, q_rest))),
                ideal._digest(ideal.task_loop, model, (1.0, None)),
                ideal._digest(ideal.joint_loop, model, (1.0, (2.0, 3.0, q_rest)))}) == 5


def test_the_digest_tells_an_argument_from_a_tuple_of_it_none_from_nan_and_reads_numbers_as_floats():
    """(x,) and x, None and nan: other arguments, other loops; an int array and the float array of the
    same values: the same loop (joint_loop reads every argument as floats)."""
    model = RobotModel.load("planar2")

    def d(*args):
        return ideal._digest(ideal.joint_loop, model, args)

    assert d(2.0) != d((2.0,)) and d(None) != d(float("nan")) and d((None,)) != d((float("nan"),))
    assert d(np.array([400, 40])) == d(np.array([400.0, 40.0])) and d(3) == d(3.0)


def test_a_loop_of_exactly_the_bound_is_kept_and_the_oldest_go_first(counted, monkeypatch):
    """SHARED_BYTES holds a loop of exactly its size; past it, the least recently used loops leave,
    one after another, until what is kept fits (the newest stays)."""
    model = RobotModel.load("planar2")
    size = 2 * 40 * 2 * 8  # q and q' of 40 instants, 2 joints
    monkeypatch.setattr(ideal, "SHARED_BYTES", size)
    runs = []
    for k in range(2):
        a = _args()
        a[6] = np.full(2, 400.0 + k)
        runs.append(a)
    first = ideal.shared(ideal.joint_loop, model, *runs[0])
    assert [id(v) for v in ideal._SHARED.values()] == [id(first)]  # (its size is the bound: kept)
    second = ideal.shared(ideal.joint_loop, model, *runs[1])
    assert [id(v) for v in ideal._SHARED.values()] == [id(second)] and len(counted) == 2
    monkeypatch.setattr(ideal, "SHARED_BYTES", 3 * size)
    kept = [ideal.shared(ideal.joint_loop, model, *_args()[:6], np.full(2, 500.0 + k), *_args()[7:]) for k in range(2)]
    assert [id(v) for v in ideal._SHARED.values()] == [id(second)] + [id(x) for x in kept]  # (3 x size: all kept)
    big = _args(k=80)  # twice the size: the two oldest leave for it
    last = ideal.shared(ideal.joint_loop, model, *big)
    assert [id(v) for v in ideal._SHARED.values()] == [id(kept[1]), id(last)]
    assert all(not a.flags.writeable for v in ideal._SHARED.values() for a in v)
