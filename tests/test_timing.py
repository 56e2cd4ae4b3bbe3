"""The master's timing models (pipeline/cosim/timing.py): a delay drawn per sample and lost samples,
held by the receiver as the newest sample by send time. The runs of the double integrator under PD
are set beside a recursion written here from the definition alone: at any instant tau the plant
holds u_j with j the latest sent among the samples that arrived by tau (a_j = s_j + d_j <= tau) and
were not lost, the integration exact between the arrivals (x'' = u held)."""
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

import units
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cosim.master import Master, Observer
from mocosim.pipeline.cosim.system import Connection, System, Unit
from mocosim.pipeline.cosim.timing import Compute, Stream, Timing
from mocosim.pipeline.errors import UserError

MS = 1_000_000
KP, KD = 100.0, 20.0


class Trace(Observer):
    """The plant's x at every instant and every draw of the timed lines."""

    def __init__(self):
        self.x, self.draws, self.computes = [], [], []

    def on_outputs(self, t_ns, unit, names, values):
        if unit == "plant":
            self.x.append(float(values[list(names).index("x")]))

    def on_timing(self, t_ns, line, delay_ns, lost, compute_ns=0, overrun=False):
        self.draws.append((t_ns, line, delay_ns, lost))
        self.computes.append((compute_ns, overrun))


def _run(cache, timing, K=300, h=MS, resume=None, checkpoint=None, every=0):
    us = [Unit("plant", build_block_fmu(units.DoubleIntegrator, None, cache)),
          Unit("ctrl", build_block_fmu(units.PD, None, cache))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", timing=timing)]
    m = Master(System(h, K * h, tuple(us), tuple(conns)), cache, resume=resume, checkpoint_path=checkpoint,
               checkpoint_every_ns=every * h)
    tr = Trace()
    res = m.run([tr])
    assert res.completed, res.reason
    return np.array(tr.x), tr.draws


def _by_definition(K, h, draws, newest=True):
    """x at t_k, k = 0..K, from x = 1, v = 0; u_j = -KP x_j - KD v_j sent at t_j with draws[j] =
    (delay, lost); the plant holds its start value 0 before the first arrival (newest=False: the
    oldest sent of those arrived since the last instant, what the rule is not)."""
    x, v, xs = 1.0, 0.0, [1.0]
    sent = []  # (s_j, a_j, u_j) of the samples not lost
    for k in range(K):
        t, t1 = k * h, (k + 1) * h
        d, lost = draws[k]
        if not lost:
            sent.append((t, t + d, -KP * x - KD * v))

        def held(tau):
            arrived = [(s, u) for s, a, u in sent if a <= tau]
            if not newest and arrived:
                fresh = [(s, u) for s, a, u in sent if tau - h < a <= tau]
                return min(fresh)[1] if fresh else max(arrived)[1]
            return max(arrived)[1] if arrived else 0.0

        cuts = sorted({a for _, a, _ in sent if t < a < t1})
        s = t
        for c in cuts + [t1]:
            dt, u = (c - s) * 1e-9, held(s)
            x, v = x + v * dt + 0.5 * u * dt * dt, v + u * dt
            s = c
        xs.append(x)
    return np.array(xs)


TRACE = (3_500_000, 500_000, 2_200_000, 1_000_000, 4_000_000, 300_000, 1_700_000, 2_700_000, 1_300_000, 50_000)


def test_a_trace_of_delays_is_replayed_and_the_newest_sample_by_send_time_is_held(cache):
    """Delays that reorder the samples (3.5 ms then 0.5 ms: the second overtakes the first, which is
    never taken), replayed in order and cyclically, against the recursion to 1e-15."""
    x, draws = _run(cache, Timing("actuator", "trace", trace_ns=TRACE))
    K = len(x) - 1
    assert [d for _, _, d, _ in draws] == [TRACE[k % len(TRACE)] for k in range(K + 1)]  # (one at t_K too)
    assert [t for t, *_ in draws] == [k * MS for k in range(K + 1)] and not any(lost for *_, lost in draws)
    want = _by_definition(K, MS, [(d, lost) for _, _, d, lost in draws])
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-15)
    fifo = _fifo(K, MS, [d for _, _, d, _ in draws])  # taking arrivals in the order they arrive differs
    assert np.abs(fifo - want).max() > 1e-4


def _fifo(K, h, delays):
    """The same loop, the plant taking whatever arrived last (no send times): what the rule is not."""
    x, v, xs, sent = 1.0, 0.0, [1.0], []
    for k in range(K):
        t, t1 = k * h, (k + 1) * h
        sent.append((t + delays[k], -KP * x - KD * v))
        cuts = sorted({a for a, _ in sent if t < a < t1})
        s = t
        for c in cuts + [t1]:
            dt = (c - s) * 1e-9
            arrived = [(a, u) for a, u in sent if a <= s]
            u = max(arrived)[1] if arrived else 0.0
            x, v = x + v * dt + 0.5 * u * dt * dt, v + u * dt
            s = c
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("timing", [
    Timing("actuator", "uniform", low_ns=MS, high_ns=4 * MS, loss_model="bernoulli", loss_p=0.2, seed=7),
    Timing("actuator", "normal", low_ns=200_000, high_ns=3 * MS, mean_ns=1.2e6, std_ns=6e5, seed=3),
    Timing("actuator", "trace", trace_ns=TRACE, loss_model="gilbert", loss_p=0.1, loss_r=0.4, seed=11),
])
def test_drawn_delays_and_losses_follow_the_definition(cache, timing):
    """Uniform delays with 20 % of the samples lost, clipped normal ones, a trace with bursts of
    losses: the run against the recursion fed the draws the run recorded, to 1e-15."""
    x, draws = _run(cache, timing)
    want = _by_definition(len(x) - 1, MS, [(d, lost) for _, _, d, lost in draws])
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-15)
    delays = np.array([d for _, _, d, _ in draws])
    assert delays.min() >= timing.min_ns and delays.max() <= timing.max_ns
    if timing.loss_model != "none":
        assert 0 < sum(lost for *_, lost in draws) < len(draws)


def test_the_same_seed_gives_the_same_run_and_another_seed_another(cache):
    spec = Timing("actuator", "uniform", low_ns=MS, high_ns=4 * MS, loss_model="bernoulli", loss_p=0.1, seed=7)
    a, da = _run(cache, spec, K=200)
    b, db = _run(cache, spec, K=200)
    assert np.array_equal(a, b) and da == db
    c, dc = _run(cache, Timing(**{**spec.__dict__, "seed": 8}), K=200)
    assert dc != da and not np.array_equal(a, c)


def test_a_resumed_run_with_jitter_equals_the_uninterrupted_one(cache, tmp_path):
    """The checkpoint carries the streams' states: the draws and the run after it are the same."""
    from mocosim.pipeline.cosim import checkpoint

    spec = Timing("actuator", "uniform", low_ns=MS, high_ns=4 * MS, loss_model="gilbert", loss_p=0.1, loss_r=0.3,
                  seed=5)
    ck = tmp_path / "ck.json"
    whole, draws = _run(cache, spec, K=200, checkpoint=ck, every=120)
    data = checkpoint.load(ck)
    assert data["k"] == 120 and set(data["streams"]) == {"actuator"}
    rest, rest_draws = _run(cache, spec, K=200, resume=data)
    assert np.array_equal(rest, whole[120:]) and rest_draws == draws[120:]


def test_the_streams_are_the_definitions():
    """Uniform: every integer of low..high, about equally often; normal: clipped, mean and std; trace:
    in order; Bernoulli: p of the samples; Gilbert: p / (p + r) of them, in bursts of mean 1 / r."""
    n = 40_000
    u = Stream(Timing("a", "uniform", low_ns=10, high_ns=13, seed=1))
    d = np.array([u.draw(k)[0] for k in range(n)])
    assert set(d) == {10, 11, 12, 13} and np.abs(np.bincount(d - 10) / n - 0.25).max() < 0.01
    g = Stream(Timing("a", "normal", low_ns=0, high_ns=10_000, mean_ns=5_000, std_ns=1_000, seed=2))
    d = np.array([g.draw(k)[0] for k in range(n)])
    assert abs(d.mean() - 5_000) < 20 and abs(d.std() - 1_000) < 20
    c = Stream(Timing("a", "normal", low_ns=4_000, high_ns=6_000, mean_ns=5_000, std_ns=5_000, seed=2))
    d = np.array([c.draw(k)[0] for k in range(n)])
    assert d.min() == 4_000 and d.max() == 6_000 and abs((d == 6_000).mean() - 0.42) < 0.01  # P(N > 0.2)
    tr = Stream(Timing("a", "trace", trace_ns=(5, 1, 9)))
    assert [tr.draw(k)[0] for k in range(7)] == [5, 1, 9, 5, 1, 9, 5]
    b = Stream(Timing("a", "fixed", low_ns=3, loss_model="bernoulli", loss_p=0.2, seed=4))
    lost = np.array([b.draw(k)[1] for k in range(n)])
    assert abs(lost.mean() - 0.2) < 0.01
    ge = Stream(Timing("a", "fixed", low_ns=3, loss_model="gilbert", loss_p=0.05, loss_r=0.25, seed=4))
    lost = np.array([ge.draw(k)[1] for k in range(n)])
    assert abs(lost.mean() - 0.05 / 0.3) < 0.015
    starts = np.flatnonzero(np.diff(lost.astype(int)) == 1)
    assert abs(lost.sum() / len(starts) - 1 / 0.25) < 0.3  # mean burst length 1 / r
    again = Stream(Timing("a", "uniform", low_ns=10, high_ns=13, seed=1))
    first = again.draw(0)
    assert again.draw(0) == first and again.k == 1  # one draw per instant, whichever connection asks


def test_two_lines_draw_independently_and_one_line_alike_every_run():
    """The streams of a line come from (seed, its name): two names draw independently, one name alike."""
    def draws(name):
        s = Stream(Timing(name, "uniform", low_ns=0, high_ns=10**6, seed=9))
        return [s.draw(k)[0] for k in range(50)]

    assert draws("sensor") != draws("actuator") and draws("sensor") == draws("sensor")


@pytest.mark.parametrize("timing, words", [
    (Timing("a", "uniform", low_ns=5, high_ns=2), "needs 0 <= low <= high"),
    (Timing("a", "trace"), "a trace needs at least one delay"),
    (Timing("a", "fixed", loss_model="bernoulli", loss_p=1.5), "loss probabilities must be in [0, 1]"),
    (Timing("a", "fixed", loss_model="gilbert", loss_p=0.1), "r = 0 loses every sample"),
    (Timing("a", "poisson"), "dist must be one of fixed, uniform, normal, trace"),
])
def test_a_timing_model_that_cannot_be_is_named(cache, timing, words):
    with pytest.raises(UserError) as err:
        _run(cache, timing, K=5)
    assert err.value.key == "connections[2].latency" and words in err.value.detail


def test_samples_that_arrive_together_give_the_newest_sent(cache):
    """Whole-period delays 3, 2, 1 ms: the samples sent at 0, 1 and 2 ms all arrive at 3 ms, and the
    plant takes the one sent at 2 ms (no step is split: every arrival is at an instant)."""
    trace = (3 * MS, 2 * MS, MS, 4 * MS, 2 * MS, 2 * MS)
    x, draws = _run(cache, Timing("actuator", "trace", trace_ns=trace))
    want = _by_definition(len(x) - 1, MS, [(d, lost) for _, _, d, lost in draws])
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-15)
    oldest = _by_definition(len(x) - 1, MS, [(d, False) for _, _, d, _ in draws], newest=False)
    assert np.abs(oldest - want).max() > 1e-4  # (what taking the oldest of them would give)


def test_a_step_is_split_only_where_a_sample_is_taken(cache, monkeypatch):
    """The plant's step from t_k is cut at the arrival of each sample sent by t_k that no newer
    sample overtakes (arrives at or before it): as many doStep calls as the definition has intervals."""
    from mocosim.pipeline.cosim import fmi

    calls = []
    real = fmi.FmuInstance.do_step
    monkeypatch.setattr(fmi.FmuInstance, "do_step", lambda self, t, h: (calls.append(self.name), real(self, t, h))[1])
    K = 300
    x, draws = _run(cache, Timing("actuator", "trace", trace_ns=TRACE), K=K)
    sent = [(k * MS, k * MS + d) for k, (_, _, d, _) in enumerate(draws)]
    taken_inside = 0
    for k in range(K):
        t, t1 = k * MS, (k + 1) * MS
        taken_inside += sum(1 for s, a in sent if s <= t < a < t1 and not any(s2 > s and a2 <= a for s2, a2 in sent))
    assert calls.count("plant") == K + taken_inside and taken_inside > 50


# ---- the scenario's lines ------------------------------------------------------------------------------
def _scenario(latency, **more):
    doc = {"name": "jitter", "robot": "planar2", "period": "1ms", "duration": 0.3, "plant": {"q0": [0.35, 0.55]},
           "controller": {"law": "computed_torque", "omega": 20, "xi": 1.0},
           "trajectory": {"kind": "quintic", "q_start": [0.35, 0.55], "q_goal": [0.9, -0.2], "t_start": 0.05,
                          "T": 0.2}, "latency": latency, "checks": {"converges": {}}}
    doc.update(more)
    return doc


def test_the_high_level_lines_become_timed_connections_one_message_each(cache):
    """latency.sensor and .actuator (a fixed value, or a delay drawn per sample), loss and seed: the
    sensor's connections (q, dq) share one line's model, the actuator has its own; the shortest delay
    orders the instant; a fixed latency without losses stays the plain delay line."""
    from mocosim.pipeline.scenario.expand import Scenario

    sc = Scenario(_scenario({"actuator": {"dist": "uniform", "low": "1ms", "high": "4ms"}, "sensor": "0.5ms",
                             "loss": {"actuator": 0.02, "sensor": {"model": "gilbert", "p": 0.01, "r": 0.5}},
                             "seed": 7}))
    conns = {c.dst: c for c in sc.to_system(cache).connections}
    act, q, dq = conns["plant.tau"], conns["controller.q"], conns["controller.dq"]
    assert act.timing == Timing("actuator", "uniform", low_ns=MS, high_ns=4 * MS, loss_model="bernoulli",
                                loss_p=0.02, seed=7) and act.latency_ns == MS
    assert q.timing == dq.timing == Timing("sensor", "fixed", low_ns=MS // 2, loss_model="gilbert", loss_p=0.01,
                                           loss_r=0.5, seed=7) and q.latency_ns == MS // 2
    plain = {c.dst: c for c in Scenario(_scenario({"actuator": "2ms"})).to_system(cache).connections}
    assert plain["plant.tau"].timing is None and plain["plant.tau"].latency_ns == 2 * MS


def test_a_trace_file_is_read_into_the_scenario_the_log_keeps(cache, tmp_path):
    """`file:` beside the scenario, one duration per line (# comments): its delays replayed, and the
    scenario the log stores holds them (the log alone re-runs the run: the draws are the same)."""
    import yaml

    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    (tmp_path / "delays.csv").write_text("# measured on the bus\n1.5ms\n0.0025\n\n700us  # a short one\n")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario({"actuator": {"dist": "trace", "file": "delays.csv"}})))
    log, res = run_scenario(Scenario.load(path), tmp_path / "out", cache_dir=cache)
    assert res.completed
    run = read_log(log)
    delays = run.signals["/timing/actuator"].fields["data"][:, 0]
    assert np.allclose(delays[:6], [1.5e-3, 2.5e-3, 0.7e-3] * 2, rtol=0, atol=1e-15)
    kept = run.scenario["latency"]["actuator"]
    assert "file" not in kept and kept["trace"] == ["1500000ns", "2500000ns", "700000ns"]
    (tmp_path / "delays.csv").unlink()
    again, _ = run_scenario(Scenario(run.scenario, str(tmp_path / "from_log.yaml")), tmp_path / "again",
                            cache_dir=cache)
    assert np.array_equal(read_log(again).signals["/joint_states"].fields["position"],
                          run.signals["/joint_states"].fields["position"])


@pytest.mark.parametrize("latency, key, words", [
    ({"actuator": {"dist": "uniform", "low": "1ms"}}, "latency.actuator.high", "a uniform delay needs its longest"),
    ({"actuator": {"dist": "normal", "low": "1ms", "high": "3ms"}}, "latency.actuator.mean", "needs its mean"),
    ({"actuator": {"dist": "uniform", "low": "3ms", "high": "1ms"}}, "latency.actuator", "needs 0 <= low <= high"),
    ({"actuator": {"dist": "trace"}}, "latency.actuator", "a trace needs its delays"),
    ({"actuator": {"dist": "trace", "file": "nowhere.csv"}}, "latency.actuator.file", "cannot read the trace"),
    ({"actuator": {"dist": "uniform", "low": "1ms", "high": "2s"}}, "latency.actuator", "not shorter than the run"),
    ({"actuator": "1ms", "loss": {"actuator": {"model": "gilbert", "p": 0.1}}}, "latency.loss.actuator.r",
     "a gilbert loss needs r"),
    ({"actuator": "1ms", "loss": {"actuator": 1.5}}, "latency.loss.actuator", "less than or equal to 1"),
    ({"actuator": {"dist": "poisson", "low": "1ms"}}, "latency.actuator", "uniform"),
])
def test_a_timing_model_a_scenario_cannot_have_is_named_by_its_key(latency, key, words):
    from mocosim.pipeline.scenario.expand import Scenario

    with pytest.raises(UserError) as err:
        Scenario(_scenario(latency), "s.yaml")
    assert err.value.key.startswith(key) and words in str(err.value), str(err.value)


@pytest.mark.parametrize("text, words", [("1ms\nsoon\n", "line 2 of the trace"), ("-1ms\n", "line 1 of the trace"),
                                         ("# nothing\n", "holds no delay"), (b"\xff\xfe", "is not text")])
def test_a_trace_file_that_is_not_one_exits_2_naming_its_line(tmp_path, text, words):
    from click.testing import CliRunner

    import yaml

    from mocosim.pipeline.cli import main

    f = tmp_path / "d.csv"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(_scenario({"actuator": {"dist": "trace", "file": "d.csv"}})))
    out = CliRunner().invoke(main, ["run", str(tmp_path / "s.yaml"), "-o", str(tmp_path)])
    assert out.exit_code == 2 and words in out.output and "latency.actuator.file" in out.output, out.output
    assert "Traceback" not in out.output


def test_one_seed_one_run_and_another_seed_another(cache, tmp_path):
    """Every channel of two runs of one jittered scenario holds the same messages; another seed draws
    other delays (and the run differs)."""
    from mocosim.pipeline.log.logreader import read_log
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    lat = {"actuator": {"dist": "uniform", "low": "1ms", "high": "4ms"}, "loss": {"actuator": 0.1}, "seed": 4}
    logs = []
    for k, seed in enumerate((4, 4, 5)):
        log, res = run_scenario(Scenario(_scenario({**lat, "seed": seed})), tmp_path / str(k), cache_dir=cache)
        assert res.completed
        logs.append(read_log(log))
    a, b, c = logs
    assert set(a.signals) == set(b.signals) and "/timing/actuator" in a.signals
    for topic, sig in a.signals.items():
        assert np.array_equal(sig.t_ns, b.signals[topic].t_ns), topic
        for name, v in sig.fields.items():
            assert np.array_equal(v, b.signals[topic].fields[name]), (topic, name)
    assert not np.array_equal(a.signals["/timing/actuator"].fields["data"], c.signals["/timing/actuator"].fields["data"])
    lost = a.signals["/timing/actuator"].fields["data"][:, 1]
    assert set(np.unique(lost)) == {0.0, 1.0} and 0.03 < lost.mean() < 0.2


# ---- the validator under the recorded timing ------------------------------------------------------------
def test_the_samples_taken_inside_each_step_are_the_definitions():
    """arrivals.taken_inside against the definition evaluated at every ns of a coarse grid: random
    delays of up to 3.5 periods, 30 % lost; the held sample just after each cut is the one named."""
    from mocosim.pipeline.validation.arrivals import taken_inside

    rng = np.random.default_rng(3)
    h, K = 100, 300
    t = np.arange(K + 1) * h
    delay = rng.integers(0, 350, K + 1)
    delay[::7] = (delay[::7] // h) * h  # some on the grid, some arriving together
    lost = rng.random(K + 1) < 0.3
    delay[:3], lost[:3] = (30, 60, 320), False  # the first samples taken inside steps (held before: none)
    delay[10:12], lost[10:12] = (150, 50), False  # sent at 1000 and 1100 ns, both arriving at 1150 ns
    inside = taken_inside(t, t, delay, lost)
    assert inside[0] == [(30, 0)] and inside[1] == [(160, 1)] and (1150, 11) in inside[11]
    assert [c for c, _ in inside[11]].count(1150) == 1
    assert taken_inside(np.arange(8) * h, np.arange(3) * h, np.array([50, 50, 50]), np.zeros(3, bool)) == \
        [[(50, 0)], [(150, 1)], [(250, 2)], [], [], [], []]  # (the samples end before the grid does)
    tau = np.arange(t[-1] + 1)
    arrived = (~lost[None, :]) & (t[None, :] + delay[None, :] <= tau[:, None])  # (ns, sample)
    held = np.where(arrived.any(axis=1), (K - np.argmax(arrived[:, ::-1], axis=1)), -1)  # the last sent arrived
    for k in range(K):
        changes = [(c, int(held[c])) for c in range(t[k] + 1, t[k + 1]) if held[c] != held[c - 1]]
        assert inside[k] == changes, k
    assert sum(map(len, inside)) > 50


def _jitter_run(cache, tmp_path, **latency):
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario

    doc = _scenario({"actuator": {"dist": "uniform", "low": "1ms", "high": "4ms"}, "loss": {"actuator": 0.05},
                     "seed": 2, **latency}, duration=0.6)
    doc["checks"] = {"energy_balance": {}}
    log, res = run_scenario(Scenario(doc), tmp_path, cache_dir=cache)
    assert res.completed
    return log


def test_the_energy_balance_of_a_jittered_run_splits_each_step_where_the_torques_arrived(cache, tmp_path, monkeypatch):
    """[14.44]-[14.45] on computed torque with delays uniform in [1, 4] ms and 5 % lost: the work of the
    torque summed over the recorded arrivals balances H; the same log judged as if the delay were its
    shortest, fixed (no /timing), or with its recorded delays 0.3 ms late, does not."""
    from mocosim.pipeline.validation import arrivals, validate as V

    log = _jitter_run(cache, tmp_path)
    r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
    assert r.passed is True and "recorded arrivals, /timing/actuator" in r.detail, r.detail
    monkeypatch.setattr(arrivals, "line_draws", lambda run, line: None)
    r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
    assert r.passed is False, r.detail
    monkeypatch.undo()
    run = V.read_log(log)
    run.signals["/timing/actuator"].fields["data"][:, 0] += 3e-4
    r = next(c for c in V.validate_log(log, log=run).results if c.check == "energy_balance")
    assert r.passed is False, r.detail


def test_the_report_states_each_timed_lines_measured_delays_and_losses(cache, tmp_path):
    from mocosim.pipeline.validation import validate as V

    log = _jitter_run(cache, tmp_path)
    run = V.read_log(log)
    d, lost, compute, overrun = run.signals["/timing/actuator"].fields["data"].T
    assert not compute.any() and not overrun.any()  # (no compute time modelled)
    came = d[lost == 0]
    rep = V.validate_log(log)
    f = rep.facts
    assert f["actuator_samples"] == len(d) == 601 and f["actuator_lost"] == pytest.approx(lost.mean(), abs=0)
    assert (f["actuator_delay_min_s"], f["actuator_delay_max_s"]) == (came.min(), came.max())
    assert 1e-3 <= came.min() < 1.1e-3 and 3.9e-3 < came.max() <= 4e-3 and 0.02 < lost.mean() < 0.09
    assert f["actuator_delay_mean_s"] == pytest.approx(came.mean(), rel=1e-12)
    words = V.facts_text(f)
    assert words == (f"actuator delay {1e3 * came.min():.4g} to {1e3 * came.max():.4g} ms (mean {1e3 * came.mean():.4g}, "
                     f"std {1e3 * came.std():.3g}), {100 * lost.mean():.3g}% of 601 samples lost")
    assert words in V.table([rep]).splitlines()[0]


def test_info_says_each_lines_model_and_margin_predicts_no_exact_boundary_under_it(cache, tmp_path):
    from click.testing import CliRunner

    from mocosim.pipeline.batch.margin import _no_prediction
    from mocosim.pipeline.cli import main
    from mocosim.pipeline.scenario.expand import Scenario

    log = _jitter_run(cache, tmp_path, sensor="0.5ms")
    out = CliRunner().invoke(main, ["info", str(log)])
    assert out.exit_code == 0
    assert ("timing:    period 1 ms, controller every 1 ms, actuator delay uniform 1 ms to 4 ms, bernoulli losses "
            "(p 0.05), sensor latency 0.5 ms") in out.output, out.output
    sc = Scenario(_scenario({"actuator": "1ms", "loss": {"actuator": 0.05}}))
    assert _no_prediction(sc, "latency.actuator").startswith("no exact delay margin with losses")
    sc = Scenario(_scenario({"actuator": "1ms", "sensor": {"dist": "uniform", "low": "0ms", "high": "1ms"}}))
    assert "the sensor's delay drawn per sample" in _no_prediction(sc, "latency.actuator")
    assert _no_prediction(Scenario(_scenario({"actuator": {"dist": "uniform", "low": "0ms", "high": "1ms"}})),
                          "latency.actuator") == ""  # (the varied line's delay is replaced by each value tried)


COMPUTE = (200_000, 1_300_000, 600_000, 1_800_000, 900_000, 400_000, 1_100_000)  # [ns], deadline 1 ms


@pytest.mark.parametrize("policy", ["late", "skip"])
def test_a_senders_compute_time_delays_its_output_and_an_overrun_is_late_or_skipped(cache, policy):
    """The controller's compute time c_k (a trace) adds to the line's 0.3 ms: the torque computed at
    t_k leaves at t_k + c_k; past the 1 ms deadline it is sent late, or never (skip: the plant keeps
    the last torque). Against the recursion to 1e-15, every overrun recorded."""
    from mocosim.pipeline.cosim.timing import Compute

    spec = Timing("actuator", "fixed", low_ns=300_000, compute=Compute("trace", trace_ns=COMPUTE, deadline_ns=MS,
                                                                       policy=policy))
    us = [Unit("plant", build_block_fmu(units.DoubleIntegrator, None, cache)),
          Unit("ctrl", build_block_fmu(units.PD, None, cache))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", timing=spec)]
    tr = Trace()
    K = 300
    assert Master(System(MS, K * MS, tuple(us), tuple(conns)), cache).run([tr]).completed
    c = [COMPUTE[k % len(COMPUTE)] for k in range(K + 1)]
    assert tr.computes == [(ck, ck > MS) for ck in c]
    draws = [(300_000 + ck, policy == "skip" and ck > MS) for ck in c]
    assert [(d, lost) for _, _, d, lost in tr.draws] == draws
    np.testing.assert_allclose(np.array(tr.x), _by_definition(K, MS, draws), rtol=0, atol=1e-15)
    other = _by_definition(K, MS, [(300_000 + ck, policy != "skip" and ck > MS) for ck in c])
    assert np.abs(other - np.array(tr.x)).max() > 1e-6  # the policies differ


def test_a_scenarios_controller_overrun_is_the_actuators_compute_time_recorded_and_reported(cache, tmp_path):
    from mocosim.pipeline.cosim.timing import Compute
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.validation import validate as V

    doc = _scenario({"actuator": "0.5ms", "seed": 3})
    doc["controller"]["overrun"] = {"dist": "uniform", "low": "0.2ms", "high": "1.4ms", "deadline": "1ms",
                                    "policy": "skip"}
    sc = Scenario(doc)
    act = {c.dst: c for c in sc.to_system(cache).connections}["plant.tau"]
    assert act.timing == Timing("actuator", "fixed", low_ns=MS // 2, seed=3,
                                compute=Compute("uniform", 200_000, 1_400_000, deadline_ns=MS, policy="skip"))
    log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    assert res.completed
    run = V.read_log(log)
    d, lost, comp, over = run.signals["/timing/actuator"].fields["data"].T
    assert np.array_equal(over, (comp > 1e-3).astype(float)) and np.array_equal(lost, over)  # skip: lost
    assert np.allclose(d, 0.5e-3 + comp, rtol=0, atol=1e-15) and 0.1 < over.mean() < 0.5
    rep = V.validate_log(log)
    words = V.facts_text(rep.facts)
    assert f", {int(over.sum())} overrun(s) of the sender's deadline (compute time up to {1e3 * comp.max():.4g} ms)" \
        in words
    for bad, key in (({"dist": "uniform", "low": "0.2ms"}, "controller.overrun.high"),
                     ({"dist": "uniform", "low": "0.2ms", "high": "1ms", "policy": "skip"}, "controller.overrun"),
                     ({"dist": "uniform", "low": "0.2ms", "high": "1ms", "policy": "never"}, "controller.overrun.policy")):
        doc["controller"]["overrun"] = bad
        with pytest.raises(UserError) as err:
            Scenario(doc, "s.yaml")
        assert err.value.key == key, str(err.value)


# ---- the streams as documented, their checkpoint states, the specs' checks ------------------------------
def test_the_draws_are_the_documented_generators_block_by_block():
    """A line's delays, loss uniforms and compute times come from PCG64 generators of
    SeedSequence([seed, crc32(line)]).spawn(3), 256 at a time: rebuilt here from numpy alone over
    three blocks."""
    import zlib

    from mocosim.pipeline.cosim.timing import BLOCK, Compute

    spec = Timing("actuator", "normal", low_ns=100, high_ns=9_000, mean_ns=4_000.0, std_ns=2_000.0,
                  loss_model="bernoulli", loss_p=0.3, seed=12,
                  compute=Compute("uniform", 5, 50, deadline_ns=40, policy="skip"))
    seqs = np.random.SeedSequence([12, zlib.crc32(b"actuator")]).spawn(3)
    gd, gl, gc = (np.random.Generator(np.random.PCG64(q)) for q in seqs)
    n = 3 * BLOCK
    d = np.concatenate([np.clip(np.rint(4_000.0 + 2_000.0 * gd.standard_normal(BLOCK)), 100, 9_000) for _ in range(3)])
    u = np.concatenate([gl.random(BLOCK) for _ in range(3)])
    c = np.concatenate([gc.integers(5, 50, size=BLOCK, endpoint=True) for _ in range(3)])
    st = Stream(spec)
    got = [st.draw(k) for k in range(n)]
    assert [g[0] for g in got] == (d + c).astype(int).tolist()
    assert [g[1] for g in got] == ((u < 0.3) | (c > 40)).tolist()
    assert all(isinstance(g[0], int) for g in got)


def test_a_gilbert_chain_starts_in_its_good_state():
    never = Stream(Timing("a", "fixed", loss_model="gilbert", loss_p=0.0, loss_r=0.5))
    assert not any(never.draw(k)[1] for k in range(2000))


def test_a_streams_state_round_trips_and_a_state_that_is_not_one_is_refused():
    """state() after some draws, restored into a fresh stream, continues the same draws (the block it
    was in drawn again, the position in it kept); the memo of the last instant comes back too."""
    from mocosim.pipeline.cosim.timing import BLOCK

    spec = Timing("a", "uniform", low_ns=0, high_ns=10**6, loss_model="gilbert", loss_p=0.2, loss_r=0.3, seed=4)
    for drawn in (0, 1, 100, BLOCK, BLOCK + 1):
        a = Stream(spec)
        for k in range(drawn):
            a.draw(k)
        saved = a.state()
        b = Stream(spec)
        b.restore(saved)
        assert (b.k, b.bad, b.last) == (a.k, a.bad, a.last)
        if drawn:
            assert b.draw(drawn - 1) == a.last[1:] and b.k == a.k  # the same instant: the same draw, no new one
        assert [b.draw(k) for k in range(drawn, drawn + 300)] == [a.draw(k) for k in range(drawn, drawn + 300)]
    good = Stream(spec).state()
    for edit, words in (({"k": -1}, "position or state"), ({"i": -1}, "position or state"),
                        ({"i": BLOCK + 1}, "position or state"), ({"bad": 1}, "position or state"),
                        ({"k": 1.5}, "position or state"), ({"last": [1, 2, 3]}, "last draw"),
                        ({"last": [1, 2.5, True]}, "last draw"), ({"last": ["1", 2, True]}, "last draw")):
        with pytest.raises(ValueError, match=words):
            Stream(spec).restore({**good, **edit})
    for edit in ({"i": 0}, {"i": BLOCK}, {"k": 0}, {"last": None}, {"last": [3, 4, False]}):
        Stream(spec).restore({**good, **edit})  # edges a state can have


@pytest.mark.parametrize("spec, period, off", [
    (Timing("a", "fixed", low_ns=2 * MS), MS, False), (Timing("a", "fixed", low_ns=1_500_000), MS, True),
    (Timing("a", "uniform", low_ns=MS, high_ns=MS), MS, False), (Timing("a", "uniform", low_ns=MS, high_ns=MS + 1), MS, True),
    (Timing("a", "trace", trace_ns=(MS, 3 * MS)), MS, False), (Timing("a", "trace", trace_ns=(MS, 3 * MS)), 2 * MS, True),
    (Timing("a", "trace", trace_ns=(0, 2 * MS)), 2 * MS, False),
])
def test_a_line_can_arrive_inside_a_step_only_where_a_delay_is_off_the_grid(spec, period, off):
    assert spec.off_grid(period) is off


@pytest.mark.parametrize("spec, words", [
    (Timing("a", "trace", trace_ns=(0, 5)), ""), (Timing("a", "trace", trace_ns=(5, -1)),
                                                 "a trace needs at least one delay, none negative"),
    (Timing("a", "uniform", low_ns=7, high_ns=7), ""),
    (Timing("a", "normal", low_ns=9, high_ns=7, mean_ns=8.0), "needs 0 <= low <= high, got low 9 ns and high 7 ns"),
    (Timing("a", "uniform", low_ns=1, high_ns=2, std_ns=-1.0), ""),  # (a std is a normal's)
    (Timing("a", "normal", low_ns=1, high_ns=2, std_ns=-1.0), "needs a finite mean and std >= 0, got mean 0.0 ns and "
                                                              "std -1.0 ns"),
    (Timing("a", "normal", low_ns=1, high_ns=2, mean_ns=float("inf")),
     "needs a finite mean and std >= 0, got mean inf ns and std 0.0 ns"),
    (Timing("a", "fixed", loss_model="burst"), "loss model must be one of bernoulli, gilbert, got 'burst'"),
    (Timing("a", "fixed", loss_model="gilbert", loss_p=0.0), ""),
    (Timing("a", "fixed", loss_model="bernoulli", loss_r=-0.1), "loss probabilities must be in [0, 1], got p 0.0 and r -0.1"),
])
def test_a_timing_model_says_what_is_wrong_with_it(spec, words):
    assert spec.problem() == words


def test_two_models_of_one_line_are_refused():
    from mocosim.pipeline.cosim.timing import streams

    a, b = Timing("bus", "fixed", low_ns=1), Timing("bus", "fixed", low_ns=2)
    assert list(streams([a, a, Timing("x")])) == ["bus", "x"]
    with pytest.raises(ValueError, match="^line 'bus' has two timing models$"):
        streams([a, b])


# ---- the generic form's lines, a trace file's limits ---------------------------------------------------
def _generic(tmp_path, connections, **more):
    import yaml

    doc = yaml.safe_load((Path(__file__).resolve().parent.parent / "scenarios" / "generic_panda_pd.yaml").read_text())
    doc["duration"], doc["connections"] = 0.05, connections
    doc.update(more)
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_the_generic_forms_connections_take_a_delay_model_losses_a_line_and_a_seed(cache, tmp_path):
    """q and dq one message (line: bus: one draw per sample for both), a trace file for the torque read
    into the scenario, the run's seed by default and a connection's own when given."""
    from mocosim.pipeline.scenario.expand import Scenario

    (tmp_path / "d.txt").write_text("1ms\n2ms  # two # hashes\n0ms\n")
    bus = {"dist": "uniform", "low": "0.5ms", "high": "2ms"}
    path = _generic(tmp_path, [{"from": "plant.q", "to": "ctrl.q", "latency": bus, "line": "bus", "loss": 0.1},
                               {"from": "plant.dq", "to": "ctrl.dq", "latency": bus, "line": "bus", "loss": 0.1},
                               {"from": "ctrl.tau", "to": "plant.tau", "latency": {"dist": "trace", "file": "d.txt"},
                                "seed": 9}], seed=5)
    sc = Scenario.load(path)
    conns = {c.dst: c for c in sc.to_system(cache).connections}
    q, dq, tau = conns["ctrl.q"], conns["ctrl.dq"], conns["plant.tau"]
    assert q.timing == dq.timing == Timing("bus", "uniform", low_ns=MS // 2, high_ns=2 * MS, loss_model="bernoulli",
                                           loss_p=0.1, seed=5)
    assert tau.timing == Timing("connection2", "trace", trace_ns=(MS, 2 * MS, 0), seed=9) and tau.latency_ns == 0
    assert sc.doc["connections"][2]["latency"] == {"dist": "trace", "trace": ["1000000ns", "2000000ns", "0ns"]}
    plain = Scenario.load(_generic(tmp_path, [{"from": "plant.q", "to": "ctrl.q", "latency": "1ms"},
                                              {"from": "plant.dq", "to": "ctrl.dq"},
                                              {"from": "ctrl.tau", "to": "plant.tau"}]))
    assert all(c.timing is None for c in plain.to_system(cache).connections)


@pytest.mark.parametrize("conn, key, words", [
    ({"latency": {"dist": "uniform", "low": "1ms"}}, "connections[0].latency.high", "a uniform delay needs its longest"),
    ({"latency": {"dist": "trace", "file": 5}}, "connections[0].latency.file", "expected the name of a file of delays"),
    ({"latency": {"dist": "trace", "file": ""}}, "connections[0].latency.file", "expected the name of a file of delays"),
    ({"loss": {"model": "gilbert", "p": 0.2}}, "connections[0].loss.r", "a gilbert loss needs r"),
    ({"latency": {"dist": "uniform", "low": "1ms", "high": "2s"}}, "connections[0].latency", "not shorter than the run"),
    ({"line": "a b"}, "connections[0].line", "should match pattern"),
])
def test_a_generic_connections_timing_mistake_names_the_file_and_the_key(tmp_path, conn, key, words):
    from mocosim.pipeline.scenario.expand import Scenario

    path = _generic(tmp_path, [{"from": "plant.q", "to": "ctrl.q", **conn}, {"from": "plant.dq", "to": "ctrl.dq"},
                               {"from": "ctrl.tau", "to": "plant.tau"}])
    with pytest.raises(UserError) as err:
        Scenario.load(path)
    assert (err.value.file, err.value.key) == (str(path), key) and words in str(err.value), str(err.value)


def test_a_trace_file_is_read_up_to_its_limit_and_every_mistake_names_the_file(tmp_path, monkeypatch):
    from mocosim.pipeline.scenario import lines

    f = tmp_path / "d.txt"
    monkeypatch.setattr(lines, "MAX_TRACE_BYTES", 12)
    f.write_text("1ms\n0ms\n2ms\n")  # 12 bytes: at the limit
    assert lines.read_trace(f, "s.yaml", "k") == [MS, 0, 2 * MS]
    f.write_text("1ms\n0ms\n2ms\n\n")  # 13
    for text, words in ((None, "is larger than 12 bytes"), ("1ms\n-2ms", "line 2 of the trace"),
                        ("x", "line 1 of the trace"), ("#\n#", "holds no delay")):
        if text is not None:
            f.write_text(text)
        with pytest.raises(UserError) as err:
            lines.read_trace(f, "s.yaml", "k")
        assert (err.value.file, err.value.key) == ("s.yaml", "k") and words in err.value.detail, err.value.detail
    with pytest.raises(UserError) as err:
        lines.read_trace(tmp_path / "none.txt", "s.yaml", "k")
    assert (err.value.file, err.value.key) == ("s.yaml", "k") and "cannot read the trace" in err.value.detail
    f.write_bytes(b"\xff")
    with pytest.raises(UserError) as err:
        lines.read_trace(f, "s.yaml", "k")
    assert err.value.file == "s.yaml" and err.value.detail.endswith("is not text")


def test_a_lines_shortest_delay_orders_the_instant_and_its_longest_is_checked_against_the_run(cache):
    """The shortest delay a line can draw is its connection's latency (the instant's order); the longest,
    the controller's compute time and clock included, must be shorter than the run."""
    from mocosim.pipeline.scenario.expand import Scenario

    sc = Scenario(_scenario({"actuator": {"dist": "trace", "trace": ["5ms", "9ms", "2ms"]}}))
    assert sc.line("actuator")[0] == 2 * MS and sc.line("actuator")[1].max_ns == 9 * MS
    assert sc.line("sensor") == (0, None)
    assert {c.dst: c for c in sc.to_system(cache).connections}["plant.tau"].latency_ns == 2 * MS
    doc = _scenario({"actuator": {"dist": "uniform", "low": "100ms", "high": "200ms"}})
    doc["controller"]["overrun"] = {"dist": "uniform", "low": "0ms", "high": "100ms"}  # 0.2 + 0.1 s: the run's 0.3 s
    with pytest.raises(UserError) as err:
        Scenario(doc, "s.yaml")
    assert err.value.key == "latency.actuator" and "a latency of 0.3 s is not shorter than the run" in err.value.detail


def test_a_lines_recorded_draws_are_read_back_exactly_or_not_at_all(cache, tmp_path):
    """line_draws: the send instants and the delays as integer ns (the recorded seconds rounded), lost as
    booleans; a channel that is not a timing's (no data, no samples, one column) reads as none."""
    from mocosim.pipeline.log.logreader import Signal
    from mocosim.pipeline.validation import arrivals, validate as V

    log = _jitter_run(cache, tmp_path)
    run = V.read_log(log)
    send, d, lost = arrivals.line_draws(run, "actuator")
    data = run.signals["/timing/actuator"].fields["data"]
    assert send.dtype == d.dtype == np.int64 and lost.dtype == bool
    assert np.array_equal(send, run.signals["/timing/actuator"].t_ns) and np.array_equal(lost, data[:, 1] != 0)
    assert np.array_equal(d, np.rint(data[:, 0] * 1e9)) and d.min() >= MS and d.max() <= 4 * MS
    assert arrivals.line_draws(run, "sensor") is None
    for fields, t in (({}, [0]), ({"data": np.zeros((0, 4))}, []), ({"data": np.zeros((1, 1))}, [0])):
        run.signals["/timing/bad"] = Signal("/timing/bad", "std_msgs/msg/Float64MultiArray", np.array(t, np.int64),
                                            fields)
        assert arrivals.line_draws(run, "bad") is None
    run.signals["/timing/gone"] = Signal("/timing/gone", "std_msgs/msg/Float64MultiArray", np.array([0, 1000]),
                                         {"data": np.array([[1e-3, 1.0, 0, 0], [1e-3, 1.0, 0, 0]])})
    facts = arrivals.timing_facts(run)
    assert facts["gone_samples"] == 2 and facts["gone_lost"] == 1.0 and "gone_delay_min_s" not in facts
    assert "gone delay none arrived, 100% of 2 samples lost" in V.facts_text(facts)


@pytest.mark.parametrize("ppm", [20_000, -20_000, 50])
def test_a_drifting_sender_clock_acts_at_its_own_instants(cache, ppm):
    """The controller's clock 2 % fast, 2 % slow, or 50 ppm fast: its instants j h / (1 + drift) (floored
    to the ns); the torque computed from the newest sample leaves at the first of them in each plant
    period; a period without one (slow) sends nothing. Against the recursion to 1e-15."""
    from mocosim.pipeline.cosim.timing import Clock

    K = 300
    tau = [j * MS * 10**6 // (10**6 + ppm) for j in range(2 * K)]  # its instants (integer ppm: exact)
    draws = []
    for k in range(K + 1):
        first = min(x for x in tau if x >= k * MS)
        draws.append((first - k * MS, first >= (k + 1) * MS))
    spec = Timing("actuator", "fixed", clock=Clock(ppm, MS))
    us = [Unit("plant", build_block_fmu(units.DoubleIntegrator, None, cache)),
          Unit("ctrl", build_block_fmu(units.PD, None, cache))]
    conns = [Connection("plant.x", "ctrl.x"), Connection("plant.v", "ctrl.v"),
             Connection("ctrl.u", "plant.u", timing=spec)]
    tr = Trace()
    assert Master(System(MS, K * MS, tuple(us), tuple(conns)), cache).run([tr]).completed
    assert [(d, lost) for _, _, d, lost in tr.draws] == draws
    assert any(lost for _, lost in draws) is (ppm < 0) and len({d for d, _ in draws}) >= 50
    np.testing.assert_allclose(np.array(tr.x), _by_definition(K, MS, draws), rtol=0, atol=1e-15)


def test_a_scenarios_controller_clock_drifts_its_torque(cache, tmp_path):
    from mocosim.pipeline.cosim.timing import Clock
    from mocosim.pipeline.scenario.expand import Scenario

    doc = _scenario({"actuator": "0.5ms"}, clocks={"controller": {"drift_ppm": 50}})
    act = {c.dst: c for c in Scenario(doc).to_system(cache).connections}["plant.tau"]
    assert act.timing == Timing("actuator", "fixed", low_ns=MS // 2, clock=Clock(50.0, MS, 0)) and act.latency_ns == MS // 2
    for latency, key in (({"actuator": "0.5ms", "sensor": "0.5ms"}, "clocks.controller"),
                         ({"actuator": "0.5ms", "loss": {"sensor": 0.1}}, "clocks.controller")):
        with pytest.raises(UserError) as err:
            Scenario(_scenario(latency, clocks={"controller": {"drift_ppm": 50}}), "s.yaml")
        assert err.value.key == key and "whole periods without losses" in err.value.detail
    with pytest.raises(UserError) as err:
        Scenario(_scenario({"actuator": "0.5ms"}, clocks={"controller": {"drift_ppm": 2e5}}), "s.yaml")
    assert err.value.key == "clocks.controller.drift_ppm" and "below 10^5" in err.value.detail


@pytest.mark.parametrize("spec, words", [
    (Timing("a", "normal", low_ns=1, high_ns=2, mean_ns=1.5, std_ns=0.0), ""),
    (Timing("a", "fixed", loss_model="bernoulli", loss_p=1.0), ""),
    (Timing("a", "fixed", loss_model="gilbert", loss_p=0.5, loss_r=1.0), ""),
    (Timing("a", "fixed", loss_model="gilbert", loss_p=0.5, loss_r=1.5), "loss probabilities must be in [0, 1], got p 0.5 "
                                                                         "and r 1.5"),
    (Timing("a", "fixed", loss_model="gilbert", loss_p=0.5), "a gilbert loss with r = 0 loses every sample after its "
                                                             "first loss"),
])
def test_a_timing_models_edges_and_its_words(spec, words):
    assert spec.problem() == words


def test_a_compute_time_model_says_what_is_wrong_and_draws_as_its_delay_would():
    from mocosim.pipeline.cosim.timing import Compute

    for c, words in ((Compute("fixed", 5, policy="skip", deadline_ns=1), ""),
                     (Compute("fixed", 5, policy="skip"), "compute time: skip needs a deadline > 0"),
                     (Compute("normal", 1, 9, mean_ns=5.0, std_ns=-1.0), "compute time: needs a finite mean and std >= 0, "
                                                                          "got mean 5.0 ns and std -1.0 ns"),
                     (Compute("normal", 1, 9, mean_ns=float("nan")), "compute time: needs a finite mean and std >= 0, "
                                                                      "got mean nan ns and std 0.0 ns"),
                     (Compute("fixed", policy="wait"), "compute time: an overrun's policy is late or skip, got 'wait'")):
        assert Timing("a", compute=c).problem() == words
    n = 20_000
    s = Stream(Timing("a", compute=Compute("normal", 0, 10_000, mean_ns=6_000.0, std_ns=500.0)))
    d = np.array([s.draw(k)[0] for k in range(n)])
    assert abs(d.mean() - 6_000) < 20 and abs(d.std() - 500) < 20
    fixed = Stream(Timing("a", low_ns=10, compute=Compute("fixed", 7, deadline_ns=1)))
    assert fixed.draw(0) == (17, False)  # late: 7 > 1 ns, still sent
    told = []
    s = Stream(Timing("a", compute=Compute("fixed", 7, deadline_ns=0)))
    s.listeners = [lambda *a: told.append(a)]
    s.draw(0)
    assert told == [(0, "a", 7, False, 7, False)]  # no deadline: never an overrun
    s = Stream(Timing("a", compute=Compute("fixed", 7, deadline_ns=7)))
    s.listeners = [lambda *a: told.append(a)]
    s.draw(0)
    assert told[-1] == (0, "a", 7, False, 7, False)  # at the deadline: not past it
    assert Timing("a", low_ns=MS, compute=Compute("uniform", 0, 500_000)).off_grid(MS)
    assert not Timing("a", low_ns=MS, compute=Compute("fixed", 0)).off_grid(MS)


def test_a_refused_stream_state_says_which_part_is_not_one():
    good = Stream(Timing("a", "uniform", low_ns=0, high_ns=9)).state()
    with pytest.raises(ValueError, match="^the stream's position or state is not one$"):
        Stream(Timing("a", "uniform", low_ns=0, high_ns=9)).restore({**good, "k": -1})
    with pytest.raises(ValueError, match="^the stream's last draw is not one$"):
        Stream(Timing("a", "uniform", low_ns=0, high_ns=9)).restore({**good, "last": [0, 1, 2]})



def test_a_scenarios_overrun_and_trace_files_anywhere_a_delay_model_is(cache, tmp_path):
    """A trace file for the sensor and for the controller's compute time are read into the document;
    the compute time rides on every form of the actuator's latency; its mistakes name the file, the
    key and what is wrong."""
    import yaml

    from mocosim.pipeline.cosim.timing import Compute
    from mocosim.pipeline.scenario.expand import Scenario

    (tmp_path / "c.txt").write_text("0.2ms\n0.4ms\n")
    (tmp_path / "s.txt").write_text("1ms\n")
    doc = _scenario({"sensor": {"dist": "trace", "file": "s.txt"},
                     "actuator": {"dist": "normal", "low": "0.1ms", "high": "1ms", "mean": "0.5ms", "std": "0.1ms"},
                     "loss": {"actuator": {"model": "gilbert", "p": 0.1, "r": 0.5}}, "seed": 2})
    doc["controller"]["overrun"] = {"dist": "trace", "file": "c.txt", "deadline": "0.3ms", "policy": "skip"}
    path = tmp_path / "o.yaml"
    path.write_text(yaml.safe_dump(doc))
    sc = Scenario.load(path)
    assert sc.doc["controller"]["overrun"]["trace"] == ["200000ns", "400000ns"]
    assert sc.doc["latency"]["sensor"] == {"dist": "trace", "trace": ["1000000ns"]}
    conns = {c.dst: c for c in sc.to_system(cache).connections}
    assert conns["plant.tau"].timing == Timing(
        "actuator", "normal", low_ns=100_000, high_ns=MS, mean_ns=500_000.0, std_ns=100_000.0, loss_model="gilbert",
        loss_p=0.1, loss_r=0.5, seed=2, compute=Compute("trace", 0, 0, trace_ns=(200_000, 400_000),
                                                        deadline_ns=300_000, policy="skip"))
    assert conns["controller.q"].timing == Timing("sensor", "trace", trace_ns=(MS,), seed=2)
    trace = _scenario({"actuator": {"dist": "trace", "trace": ["1ms"]}, "loss": {"actuator": {"model": "gilbert",
                                                                                              "p": 0.1, "r": 0.4}}})
    trace["controller"]["overrun"] = {"dist": "uniform", "low": "0.1ms", "high": "0.2ms"}
    t = {c.dst: c for c in Scenario(trace).to_system(cache).connections}["plant.tau"].timing
    assert (t.loss_r, t.compute) == (0.4, Compute("uniform", 100_000, 200_000))
    for bad, key, words in (
            ({"dist": "trace"}, "controller.overrun", "a trace needs its compute times (trace: [...] or file: ...)"),
            ({"dist": "normal", "low": "0.1ms", "high": "1ms"}, "controller.overrun.mean",
             "a normal compute time needs its mean"),
            ({"dist": "normal", "low": "0.1ms"}, "controller.overrun.high", "a normal compute time needs its longest "
                                                                           "value, high"),
            ({"dist": "uniform", "low": "0.1ms", "high": "1ms", "policy": "skip"}, "controller.overrun",
             "skip needs a deadline > 0")):
        doc = _scenario({"actuator": "0.5ms"})
        doc["controller"]["overrun"] = bad
        with pytest.raises(UserError) as err:
            Scenario(doc, "s.yaml")
        assert (err.value.file, err.value.key, err.value.detail) == ("s.yaml", key, words)
    for lat, key, words in (({"actuator": {"dist": "trace"}}, "latency.actuator", "a trace needs its delays (trace: "
                                                                                  "[...] or file: ...)"),
                            ({"actuator": {"dist": "normal", "low": "1ms", "high": "2ms"}}, "latency.actuator.mean",
                             "a normal delay needs its mean"),
                            ({"actuator": "1ms", "loss": {"actuator": {"model": "gilbert", "p": 0.1}}},
                             "latency.loss.actuator.r", "a gilbert loss needs r, the probability of leaving a burst"),
                            ({"actuator": {"dist": "uniform", "low": "2ms", "high": "1ms"}}, "latency.actuator",
                             "needs 0 <= low <= high, got low 2000000 ns and high 1000000 ns")):
        with pytest.raises(UserError) as err:
            Scenario(_scenario(lat), "s.yaml")
        assert (err.value.file, err.value.key, err.value.detail) == ("s.yaml", key, words)


def test_a_trace_file_that_never_ends_is_refused_at_the_limit_and_the_reasons_are_exact(tmp_path, monkeypatch):
    from mocosim.pipeline.scenario import lines

    monkeypatch.setattr(lines, "MAX_TRACE_BYTES", 1000)
    with pytest.raises(UserError) as err:
        lines.read_trace(Path("/dev/zero"), "s.yaml", "k")  # read up to the limit, never to an end
    assert err.value.detail == "the trace /dev/zero is larger than 1000 bytes"
    with pytest.raises(UserError) as err:
        lines.read_trace(tmp_path / "none.txt", "s.yaml", "k")
    assert err.value.detail == f"cannot read the trace {tmp_path / 'none.txt'} (No such file or directory)"
    (tmp_path / "d.txt").write_text("1ms\n-2ms\n")
    with pytest.raises(UserError) as err:
        lines.read_trace(tmp_path / "d.txt", "s.yaml", "k")
    assert err.value.detail == f"line 2 of the trace {tmp_path / 'd.txt'}: a delay is >= 0, got '-2ms'"


def test_the_facts_of_a_compute_time_without_overruns_and_a_two_column_channel(cache, tmp_path):
    from mocosim.pipeline.log.logreader import Signal
    from mocosim.pipeline.validation import arrivals, validate as V

    run = V.read_log(_jitter_run(cache, tmp_path))
    run.signals["/timing/c"] = Signal("/timing/c", "std_msgs/msg/Float64MultiArray", np.array([0, 1000]),
                                      {"data": np.array([[1e-3, 0, 2e-4, 0], [2e-3, 0, 3e-4, 0]])})
    run.signals["/timing/old"] = Signal("/timing/old", "std_msgs/msg/Float64MultiArray", np.array([0, 1000]),
                                        {"data": np.array([[1e-3, 0], [2e-3, 1]])})
    f = arrivals.timing_facts(run)
    assert (f["c_compute_max_s"], f["c_overruns"]) == (3e-4, 0.0) and "old_compute_max_s" not in f
    assert arrivals.line_draws(run, "old")[1].tolist() == [MS, 2 * MS] and f["old_lost"] == 0.5


def test_a_clocks_instants_count_from_its_start_and_its_offset_adds_to_the_lines_delay():
    from mocosim.pipeline.cosim.timing import Clock

    c = Clock(20_000, MS, start_ns=300_000)  # its instants: 0.3 ms + j h / 1.02
    inst = [300_000 + j * MS * 10**6 // (10**6 + 20_000) for j in range(20)]
    for t in (0, 300_000, 1_000_000, 5_000_000, 5_100_000):
        assert c.first_instant(t) == min(x for x in inst if x >= t) if t >= 300_000 else c.first_instant(t) <= 300_000
    s = Stream(Timing("a", "fixed", low_ns=250_000, clock=Clock(20_000, MS)))
    for k in range(60):
        offset = Clock(20_000, MS).first_instant(k * MS) - k * MS
        assert s.draw(k * MS) == (250_000 + offset, offset >= MS)
    assert Timing("a", low_ns=MS, clock=Clock(50, MS)).off_grid(MS)
    # a trace on the period's grid is off it with a drifting clock or a compute time (its instants are)
    on_grid = Timing("a", "trace", trace_ns=(MS, 2 * MS))
    assert not on_grid.off_grid(MS)
    assert dataclasses.replace(on_grid, clock=Clock(50, MS)).off_grid(MS)
    assert dataclasses.replace(on_grid, compute=Compute("fixed", 200_000)).off_grid(MS)
    assert not dataclasses.replace(on_grid, compute=Compute("fixed", 0)).off_grid(MS)
    for clock, words in ((Clock(99_999, 1), ""), (Clock(1e5, MS), "a clock's drift is a finite number of ppm below "
                                                                     "10^5, got 100000.0"),
                         (Clock(float("nan"), MS), "a clock's drift is a finite number of ppm below 10^5, got nan"),
                         (Clock(5, 0), "a clock's period is > 0, got 0 ns")):
        assert clock.problem() == words
        assert Timing("a", clock=clock).problem() == words


def test_a_deadline_of_one_nanosecond_is_a_deadline():
    from mocosim.pipeline.cosim.timing import Compute

    s = Stream(Timing("a", compute=Compute("fixed", 2, deadline_ns=1, policy="skip")))
    assert s.draw(0) == (2, True)


def test_every_form_of_a_line_carries_its_loss_and_the_controllers_clock(cache, tmp_path):
    from mocosim.pipeline.cosim.timing import Clock
    from mocosim.pipeline.scenario.expand import Scenario

    clocks = {"controller": {"drift_ppm": 50}}
    for lat, dist in (({"dist": "trace", "trace": ["1ms"]}, "trace"),
                      ({"dist": "uniform", "low": "1ms", "high": "2ms"}, "uniform")):
        sc = Scenario(_scenario({"actuator": lat, "loss": {"actuator": {"model": "bernoulli", "p": 0.1}}},
                                clocks=clocks))
        t = {c.dst: c for c in sc.to_system(cache).connections}["plant.tau"].timing
        assert (t.dist, t.loss_model, t.loss_p, t.loss_r, t.clock) == (dist, "bernoulli", 0.1, 0.0, Clock(50.0, MS, 0))
    path = _generic(tmp_path, [{"from": "plant.q", "to": "ctrl.q", "latency": {"dist": "trace", "file": 5}},
                               {"from": "plant.dq", "to": "ctrl.dq"}, {"from": "ctrl.tau", "to": "plant.tau"}])
    with pytest.raises(UserError) as err:
        Scenario.load(path)
    assert err.value.detail == "expected the name of a file of delays, got 5"
    (tmp_path / "bad.txt").write_text("soon\n")
    doc = _scenario({"actuator": "0.5ms"})
    doc["controller"]["overrun"] = {"dist": "trace", "file": "bad.txt"}
    (tmp_path / "o.yaml").write_text(__import__("yaml").safe_dump(doc))
    with pytest.raises(UserError) as err:
        Scenario.load(tmp_path / "o.yaml")
    assert (err.value.file, err.value.key) == (str(tmp_path / "o.yaml"), "controller.overrun.file")


def test_two_timing_models_on_one_line_are_a_users_mistake_named_at_load(cache, tmp_path):
    from mocosim.pipeline.scenario.expand import Scenario

    path = _generic(tmp_path, [{"from": "plant.q", "to": "ctrl.q", "latency": "1ms", "loss": 0.1, "line": "bus"},
                               {"from": "plant.dq", "to": "ctrl.dq", "latency": "2ms", "loss": 0.1, "line": "bus"},
                               {"from": "ctrl.tau", "to": "plant.tau"}])
    system = Scenario.load(path).to_system(cache)
    with pytest.raises(UserError) as err:
        Master(system, cache)  # (the plan checks the system's connections)
    assert err.value.key == "connections[1].line" and "line 'bus' has another timing model" in err.value.detail


def test_a_checkpoint_whose_draws_are_not_a_state_is_refused_by_key(cache, tmp_path):
    from mocosim.pipeline.cosim import checkpoint

    spec = Timing("actuator", "uniform", low_ns=MS, high_ns=3 * MS, seed=5)
    ck = tmp_path / "ck.json"
    _run(cache, spec, K=50, checkpoint=ck, every=20)
    data = checkpoint.load(ck)
    data["streams"]["actuator"]["k"] = -1
    data["seal"] = checkpoint.seal_of(data)  # (sealed again: the contents are checked, not only the seal)
    with pytest.raises(UserError) as err:
        _run(cache, spec, K=50, resume=data)
    assert err.value.key == "--resume" and err.value.detail == (
        "the checkpoint's draws of line 'actuator' are not a state of its timing model (the stream's position or "
        "state is not one)")


def test_the_energy_balance_of_a_jittered_run_says_it_split_at_the_recorded_arrivals(cache, tmp_path):
    """Its detail: the check's own words, then where it split the steps (the recorded arrivals, not the
    shortest delay's fraction of a period, even when that delay is 0.5 ms)."""
    from mocosim.pipeline.validation import validate as V

    for low in ("1ms", "0.5ms"):
        log = _jitter_run(cache, tmp_path / low, actuator={"dist": "uniform", "low": low, "high": "2.5ms"})
        r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
        tail = " (each step split at the torques' recorded arrivals, /timing/actuator)"
        assert r.passed is True and r.detail.endswith(tail) and len(r.detail) > len(tail) + 10, r.detail
        assert "after its start" not in r.detail


def test_the_energy_balance_of_a_jittered_saturating_run_counts_the_torque_the_plant_applied(cache, tmp_path):
    """The plant saturates at 1.5 and 0.5 N m (planar2 under computed torque asks for more): the work over the
    steps the arrivals split is that of the saturated torques, so the identity closes; the same log
    judged with the torques as commanded (no saturation read) does not close."""
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.validation import validate as V

    doc = _scenario({"actuator": {"dist": "uniform", "low": "0.5ms", "high": "2.5ms"}, "seed": 3}, duration=0.4)
    doc["plant"] = {"q0": [0.35, 0.55], "tau_max": [1.5, 0.5]}  # (below 1 N m on joint 2: the threshold is 0)
    doc["trajectory"] = {"kind": "sines", "q_offset": [0.35, 0.55], "amplitude": [[0.3, 0.3], [0, 0], [0, 0]],
                         "omega": [[25.0, 30.0], [1, 1], [1, 1]]}  # out and back: torques of both signs
    doc["checks"] = {"energy_balance": {}}
    log, res = run_scenario(Scenario(doc), tmp_path, cache_dir=cache)
    assert res.completed
    run = V.read_log(log)
    cmd = run.signals["/controller/tau"].fields["effort"]
    assert (np.abs(cmd) > [1.5, 0.5]).mean(axis=0).min() > 0.05  # each joint saturates on a good share of the steps
    assert (cmd > [1.5, 0.5]).any() and (cmd < [-1.5, -0.5]).any()  # at both ends of its range
    r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
    assert r.passed is True, r.detail
    params = json.loads(run.attachments["resolved_parameters.json"])
    params["plant"]["tau_max"] = [0.0, 0.0]  # the log read as if the plant did not saturate
    run.attachments["resolved_parameters.json"] = json.dumps(params).encode()
    r = next(c for c in V.validate_log(log, log=run).results if c.check == "energy_balance")
    assert r.passed is False, r.detail


def test_the_energy_balance_of_a_jittered_run_with_friction_integrates_the_split_steps_with_it(cache, tmp_path):
    """The shipped PUMA 560 PID scenario (its viscous and Coulomb friction, smooth sign with the plant's v_eps,
    from its own q0 along its quintic reference) with delays uniform in [0.5, 2.5] ms: the plant's own
    integration of each piece of a split step (friction included) balances H against the work in and the
    friction losses; the losses are far above the tolerance."""
    from mocosim.pipeline.run import run_scenario
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.pipeline.validation import validate as V

    sc = Scenario.load(Path(__file__).resolve().parent.parent / "scenarios" / "puma560_pid.yaml",
                       ["duration=0.6", "latency.actuator={dist: uniform, low: 0.5ms, high: 2.5ms}", "seed=3",
                        "checks={energy_balance: {}}"])
    log, res = run_scenario(sc, tmp_path, cache_dir=cache)
    assert res.completed
    r = next(c for c in V.validate_log(log).results if c.check == "energy_balance")
    assert r.passed is True and r.detail.endswith("(each step split at the torques' recorded arrivals, "
                                                  "/timing/actuator)"), r.detail
    rd = V.RunData(V.read_log(log))
    assert rd.plant.Fv.any() and rd.plant.Fc.any() and rd.v_eps > 0
    assert np.abs(rd.q_d - rd.q_d[0]).max() > 0.01 and np.abs(rd.q[0]).max() > 0.1  # moving, from qn
    fp = np.einsum("ki,ki->k", np.array([rd.plant.friction(b, rd.v_eps) for b in rd.dq]), rd.dq)
    tol = float(re.search(r"\(tolerance ([0-9.e+-]+) J\)", r.detail).group(1))
    assert float(np.sum(0.5 * (fp[1:] + fp[:-1]) * np.diff(rd.t))) > 100 * tol


def test_a_timing_record_of_samples_the_torque_channel_does_not_hold_is_refused(cache, tmp_path):
    from mocosim.pipeline.errors import UserError
    from mocosim.pipeline.validation import validate as V

    log = _jitter_run(cache, tmp_path)
    run = V.read_log(log)
    del run.signals["/controller/tau"].fields["effort"]
    with pytest.raises(UserError, match=r"^.*the log's /timing/actuator names samples the commanded torque "
                                        r"\(/controller/tau\) does not hold") as err:
        V.validate_log(log, log=run)
    assert err.value.file == str(log)
