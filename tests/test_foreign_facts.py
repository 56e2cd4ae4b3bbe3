"""The timing facts of a foreign bag (pipeline/foreign.py `facts`), the joint order of its JointState
and its sample times, on data whose answers are written here by hand: a period, its jitter and a
gap of known sizes; a torque that follows the command by a known number of samples."""
import math

import numpy as np
import pytest

from mocosim.pipeline.errors import UserError
from mocosim.pipeline.foreign import _ordered, _times, facts
from mocosim.pipeline.log.logreader import Signal

MS = 1_000_000


def _t(steps_ms):
    return np.concatenate([[0], np.cumsum(np.round(np.array(steps_ms) * MS))]).astype(np.int64)


def test_period_jitter_and_gaps_by_hand():
    """Steps of 1, 1, 1, 1.2, 0.8, 1, 1 and 5 ms: the median period 1 ms; the 5 ms step is a gap
    (above 1.5 periods), the others' standard deviation sqrt(0.08/7) ms and largest distance 0.2 ms;
    no command: no latency (NaN). Without a gap the longest gap is 0."""
    f = facts(_t([1, 1, 1, 1.2, 0.8, 1, 1, 5]))
    assert f["sample_period_s"] == pytest.approx(1e-3, rel=1e-12)
    assert f["jitter_std_s"] == pytest.approx(math.sqrt(0.08 / 7) * 1e-3, rel=1e-9)
    assert f["jitter_max_s"] == pytest.approx(0.2e-3, rel=1e-9)
    assert (f["gaps"], f["longest_gap_s"]) == (1, pytest.approx(5e-3, rel=1e-12))
    assert math.isnan(f["command_latency_s"])
    f = facts(_t([1, 1.2, 1, 1]))
    assert (f["gaps"], f["longest_gap_s"]) == (0, 0.0)
    assert f["jitter_max_s"] == pytest.approx(0.2e-3, rel=1e-9)


def _command(k, n=2, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    c = np.zeros((k, n))
    c[:, 1] = scale * np.cumsum(rng.standard_normal(k))  # joint 1 moves most; joint 0 barely
    c[:, 0] = 1e-3 * scale * rng.standard_normal(k)
    return c


def _delayed(c, lag):
    return np.vstack([np.repeat(c[:1], lag, axis=0), c[:len(c) - lag]])


@pytest.mark.parametrize("lag", [0, 3, 17])
def test_the_command_latency_is_the_lag_of_the_best_correlation(lag):
    """The applied torque is the command `lag` samples later: the latency is lag periods, found on
    the joint whose command moves most (joint 1 here; joint 0's own torque is unrelated noise), for
    any torque scale (1e-3 N m or 1e3 N m)."""
    k = 400
    for scale in (1e-3, 1.0, 1e3):
        c = _command(k, scale=scale)
        e = _delayed(c, lag)
        e[:, 0] = np.random.default_rng(9).standard_normal(k) * 1e-3 * scale
        assert facts(_t([1] * (k - 1)), c, e)["command_latency_s"] == pytest.approx(lag * 1e-3, rel=1e-9), scale
        assert facts(_t([1] * (k - 1)), c, 0.01 * e)["command_latency_s"] == pytest.approx(lag * 1e-3, rel=1e-9)


def test_no_latency_where_it_cannot_be_measured():
    """NaN with no command or no torque, from 8 samples or fewer (9 is enough for a lag of one:
    lags up to a quarter of the increments), with a command that does not move (no correlation to
    take), with a torque unrelated to the command, and for a lag of 200 samples or more (the
    search's end; 199 is found)."""
    c = _command(9)
    assert facts(_t([1] * 8), c, _delayed(c, 1))["command_latency_s"] == pytest.approx(1e-3, rel=1e-9)
    c8 = _command(8)
    assert math.isnan(facts(_t([1] * 7), c8, _delayed(c8, 1))["command_latency_s"])
    assert math.isnan(facts(_t([1] * 7), c8, c8)["command_latency_s"])  # (even the torque the command itself)
    c = _command(400)
    for command, effort in ((c, None), (None, c), (np.ones((400, 2)), c), (c, _command(400, seed=5))):
        assert math.isnan(facts(_t([1] * 399), command, effort)["command_latency_s"])
    c = _command(1200)
    assert facts(_t([1] * 1199), c, _delayed(c, 199))["command_latency_s"] == pytest.approx(0.199, rel=1e-9)
    assert math.isnan(facts(_t([1] * 1199), c, _delayed(c, 200))["command_latency_s"])


def _js(labels, stamps=None, k=3):
    t = np.arange(k, dtype=np.int64) * MS + 5 * MS
    return Signal("/joint_states", "sensor_msgs/msg/JointState", t, {"position": np.zeros((k, len(labels) or 2))},
                  labels, stamps)


def test_the_joint_order_and_the_sample_times():
    """A JointState's columns are put in the robot's order by name; one without names is taken in
    the robot's order; one that lacks a joint names it, the map file and key, its joints (cut at 200
    characters). Header stamps time the samples; all-zero stamps (a writer that leaves them unset)
    or none: the log times."""
    assert list(_ordered(_js(["b", "a", "c"]), ["a", "b", "c"], "m.yaml", "k")) == [1, 0, 2]
    assert list(_ordered(_js([]), ["a", "b"], "m.yaml", "k")) == [0, 1]
    with pytest.raises(UserError) as err:
        _ordered(_js(["a", "c"]), ["a", "b"], "m.yaml", "topics.joint_states")
    assert (err.value.file, err.value.key, err.value.detail) == (
        "m.yaml", "topics.joint_states", "/joint_states names no joint 'b' (its joints: a, c)")
    long = [f"joint_{i:03d}_" + "x" * 20 for i in range(20)]
    with pytest.raises(UserError) as err:
        _ordered(_js(long), ["nope"], "m.yaml", "k")
    assert err.value.detail == f"/joint_states names no joint 'nope' (its joints: {', '.join(long)[:200]})"
    stamps = np.array([7, 8, 9], dtype=np.int64) * MS
    assert list(_times(_js(["a"], stamps))) == list(stamps)
    js = _js(["a"], np.zeros(3, dtype=np.int64))
    assert list(_times(js)) == list(js.t_ns)
    js = _js(["a"], None)
    assert list(_times(js)) == list(js.t_ns)


def test_a_drifting_command_is_correlated_by_its_increments_about_their_mean():
    """A command that ramps (its increments have a mean far above their spread) and a torque that
    follows it 5 samples late: the increments are centred before they are correlated, so the lag
    is found (uncentred, the ramp's constant increment would correlate at every lag alike)."""
    k = 400
    rng = np.random.default_rng(3)
    c = np.zeros((k, 2))
    c[:, 1] = 50.0 * np.arange(k) + np.cumsum(rng.standard_normal(k))
    c[:, 0] = 1e-3 * rng.standard_normal(k)
    e = _delayed(c, 5)
    assert facts(_t([1] * (k - 1)), c, e)["command_latency_s"] == pytest.approx(5e-3, rel=1e-9)
    e2 = e.copy()
    e2[:, 1] += 1e4 * np.arange(k)  # a torque with its own drift: still the command's lag
    assert facts(_t([1] * (k - 1)), c, e2)["command_latency_s"] == pytest.approx(5e-3, rel=1e-9)
