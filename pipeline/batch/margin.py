"""`mocosim margin`: where a claim stops holding, found by bisection over one scalar scenario key
(a latency, a gain, the period, a payload mass), with the analytic prediction beside it where
one exists (computed torque against its delay: pipeline/validation/margins.py)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..run import run_scenario, safe_name
from ..scenario.expand import Scenario
from ..scenario.schema import Delay, Loss, is_duration_key, parse_duration
from ..validation.adapters import known_check
from ..validation.validate import validate_log

CT_LAWS = ("computed_torque", "computed_torque_predictive")
MAX_HALVINGS = 30  # a bisection's runs after its two ends
JITTER_KEY = "latency.actuator.high"  # the key along which the mean-square boundary is predicted


@dataclass
class Probe:
    """One run of the bisection: the value tried, the verdict, its log."""
    value: float          # ns for durations, else as given
    verdict: str
    log: Path
    detail: str


@dataclass
class MarginResult:
    """Where a claim stops holding along one key: the last value it held at, the first it failed at,
    every probe."""
    key: str
    claim: str
    duration_key: bool
    lo: float             # the last value with the verdict at `lo`
    hi: float             # the first value with the other verdict
    verdict_lo: str
    verdict_hi: str
    probes: list[Probe] = field(default_factory=list)
    predicted: float | None = None   # the analytic boundary, same units as lo/hi
    predicted_how: str = ""
    flipped: bool = True

    def fmt(self, v: float) -> str:
        """A value of the key as text (durations in ms)."""
        return f"{v / 1e6:.4g} ms" if self.duration_key else f"{v:.6g}"

    @property
    def boundary(self) -> float:
        """The middle of the last bracket [lo, hi]."""
        return 0.5 * (self.lo + self.hi)


def _as_value(v, duration: bool, what: str) -> float:
    try:
        return float(parse_duration(v)) if duration else float(v)
    except (TypeError, ValueError):
        raise UserError(f"expected {'a duration such as 5ms' if duration else 'a number'}, got {v!r}",
                        key=what) from None


def _setting(value: float, duration: bool):
    return f"{int(round(value))}ns" if duration else value


def operating_points(sc: Scenario, count: int = 9) -> list[np.ndarray]:
    """The reference's poses the loop sits at: the trajectory sampled at `count` instants over the run
    (a set point: one pose)."""
    from mocosim.controllers.registry import TRAJECTORIES

    traj = TRAJECTORIES[sc.typed.trajectory.kind](None, sc.resolved["trajectory"], len(sc.resolved["plant"]["q0"]))
    T = sc.typed.duration * 1e-9
    poses = [traj.sample(T * i / (count - 1))[0] for i in range(count)]
    unique = [p for i, p in enumerate(poses) if not any(np.array_equal(p, o) for o in poses[:i])]
    return unique


def _no_prediction(sc: Scenario, key: str) -> str:
    """Why the scenario's loop has no exact delay margin along `key` ('' when it has one, up to
    its friction): the generic form, a law other than computed torque, a key other than a
    latency, a model error, a saturating plant or sensors that are not ideal."""
    if sc.generic:
        return "no prediction for the generic form (the loop's structure is the user's)"
    if sc.law not in CT_LAWS:
        return f"no prediction for law {sc.law!r} (computed torque only: its linearisation is exact)"
    if key == JITTER_KEY:
        return _unmodelled(sc)
    if key not in ("latency.actuator", "latency.sensor"):
        return f"no prediction along {key} (the actuator or sensor latency, or {JITTER_KEY})"
    lat, varied = sc.typed.latency, key.split(".")[1]
    other = "sensor" if varied == "actuator" else "actuator"
    if isinstance(getattr(lat, other), Delay) or lat.loss.actuator != 0 or lat.loss.sensor != 0:
        return (f"no exact delay margin with losses, or with the {other}'s delay drawn per sample (the mean-square "
                f"analysis is along {JITTER_KEY})")
    return _unmodelled(sc)


def _unmodelled(sc: Scenario) -> str:
    """Why the loop is not computed torque's exact error equation ('' when it is): a model error,
    a saturating plant, sensors that are not ideal."""
    pm, p = sc.resolved["plant"], sc.resolved["controller"]
    exact = all(float(np.max(np.abs(pm[k] - p[k]))) == 0 for k in ("payload_mass", "payload_com", "param_error",
                                                                    "param_error_seed") if k in pm)
    if not exact:
        return "no exact prediction: the controller's model differs from the plant's (a model error)"
    if np.any(pm["tau_max"] > 0) or np.any(pm["encoder_resolution"] > 0) or np.any(pm["velocity_noise"] > 0):
        return "no exact prediction: the plant saturates or its sensors are not ideal"
    return ""


def _friction_unpredictable(model, pm: dict) -> str:
    """Why the plant's friction leaves no exact prediction ('' when viscous friction or none)."""
    has_friction = bool(np.any(model.Fv) or np.any(model.Fc) or np.any(model.Foff))
    if has_friction and not int(pm["friction"]):
        return ("no exact prediction: the plant has no friction (plant.friction: 0) but the law's model "
                "compensates the robot's (a model error)")
    if int(pm["friction"]) and (np.any(model.Fc) or np.any(model.Foff)):
        return ("no exact prediction: Coulomb friction (the robot's Fc) has no linearisation at rest, and "
                "it damps small oscillations: the boundary lies beyond the frictionless loop's")
    return ""


def _jitter_unpredictable(sc: Scenario) -> str:
    """Why the random-delay analysis does not apply to the scenario ('' when it does): its model is the
    actuator's delays uniform and i.i.d. (Bernoulli losses allowed) on computed torque's exact,
    frictionless error equation, no other timing."""
    from mocosim.controllers.block import perturbed_model
    from mocosim.controllers.model import RobotModel

    lat = sc.typed.latency
    a, loss = lat.actuator, lat.loss.actuator
    if not isinstance(a, Delay) or a.dist != "uniform":
        return f"no mean-square prediction: latency.actuator is not a uniform delay (vary {JITTER_KEY} of one)"
    if lat.sensor != 0 or lat.loss.sensor != 0 or sc.typed.controller.overrun is not None \
            or sc.typed.clocks.controller is not None:
        return ("no mean-square prediction with a sensor latency or losses, an overrun model or a drifting clock (its "
                "model: the actuator's delays alone)")
    if isinstance(loss, Loss) and loss.model == "gilbert":
        return "no mean-square prediction with bursts of losses (its model: losses drawn independently)"
    why = _no_prediction(sc, JITTER_KEY)
    if why:
        return why
    model = perturbed_model(RobotModel(sc.spec), sc.resolved["plant"])
    if int(sc.resolved["plant"]["friction"]) and (np.any(model.Fv) or np.any(model.Fc) or np.any(model.Foff)):
        return "no mean-square prediction with friction (its model: the frictionless error equation)"
    return ""


def predicted_jitter_boundary(sc: Scenario) -> tuple[float | None, str]:
    """Computed torque with an exact model and delays on its actuator line drawn i.i.d. uniform over
    [low, high] (Bernoulli losses allowed): the largest `high` [ns] that keeps the error equation of
    every joint (the double integrator under PD, zero-order hold) stable almost surely (the top
    Lyapunov exponent of the random product below 0: what one run, a sample path, shows), with the
    mean-square boundary (the second-moment operator's spectral radius below 1: the expected energy;
    never beyond the other) in words (validation/jitter.py, the delays on a grid of h/1000). (None,
    why) where the model does not apply."""
    from ..validation.jitter import almost_sure_jitter_margin, mean_square_jitter_margin, worst_case_jitter_margin

    why = _jitter_unpredictable(sc)
    if why:
        return None, why
    lat = sc.typed.latency
    a, loss = lat.actuator, lat.loss.actuator
    p = float(loss.p if isinstance(loss, Loss) else loss)
    h = sc.typed.period * 1e-9
    res, low = h / 1000, a.low * 1e-9
    gains = sc.resolved["controller"]
    n = len(sc.resolved["plant"]["q0"])
    omega, xi = (np.broadcast_to(np.asarray(gains[k], float), (n,)) for k in ("omega", "xi"))
    joints = sorted(set(zip(omega.tolist(), xi.tolist())))
    J = min(almost_sure_jitter_margin(w * w, 2 * z * w, h, low, res, p) for w, z in joints)
    J_ms = min(mean_square_jitter_margin(w * w, 2 * z * w, h, low, res, p) for w, z in joints)
    J_wc = min(worst_case_jitter_margin(w * w, 2 * z * w, h, low, res) for w, z in joints) if not p else None
    if J >= h - low - 2 * res:
        return None, "no prediction: the boundary lies at a period or beyond (samples overtaking others)"
    how = (f"computed torque's error equation per joint (Kp = omega^2, Kd = 2 xi omega, h = {h * 1e3:g} ms, "
           f"zero-order hold) under delays drawn i.i.d. uniform over [low, high]"
           + (f" with {100 * p:g} % of the samples lost" if p else "")
           + ": stable almost surely (the top Lyapunov exponent below 0: every run) up to this high; "
           f"mean-square stable (the expected energy decays) up to {(low + J_ms) * 1e3:.4g} ms"
           + (f"; stable for every delay sequence within [low, high] up to {(low + J_wc) * 1e3:.4g} ms (a common "
              "Lyapunov function)" if J_wc is not None else ""))
    return (low + J) * 1e9, how


def predicted_margin(sc: Scenario, key: str) -> tuple[float | None, str]:
    """Computed torque with an exact model and a delay on its loop: the exact delay margin of the
    sampled loop linearised at rest at each of the reference's poses, gravity (and viscous friction)
    compensated from the delayed state (margins.linearised_delay_margin), the smallest over the
    poses; the sensor latency counts in whole periods (the law reads the newest sample arrived by
    its instant). (None, why) where no exact prediction exists."""
    from mocosim.controllers.block import perturbed_model
    from mocosim.controllers.model import RobotModel
    from ..validation.margins import linearised_delay_margin

    if key == JITTER_KEY:
        return predicted_jitter_boundary(sc)
    why = _no_prediction(sc, key)
    if why:
        return None, why
    pm, p = sc.resolved["plant"], sc.resolved["controller"]
    model = perturbed_model(RobotModel(sc.spec), pm)
    why = _friction_unpredictable(model, pm)
    if why:
        return None, why
    Fv = np.diag(model.Fv) if int(pm["friction"]) else np.zeros((model.n, model.n))
    Kp, Kd = (np.broadcast_to(np.asarray(p[k], float), (model.n,)) for k in ("omega", "xi"))
    Kp, Kd = Kp * Kp, 2 * Kd * Kp
    h = sc.typed.period * 1e-9
    margins = []
    for q in operating_points(sc):
        A = model.A(q)
        eye = np.eye(model.n)
        G = np.array([(model.Q(q + 1e-6 * d) - model.Q(q - 1e-6 * d)) / 2e-6 for d in eye]).T  # dQ/dq [N m/rad]
        margins.append(linearised_delay_margin(Kp, Kd, np.linalg.solve(A, G), np.linalg.solve(A, Fv), h))
    total = min(margins)
    lat = sc.typed.latency
    sensor_steps = -(-lat.sensor // sc.typed.period)  # ceil: whole periods
    how = (f"the sampled loop linearised at the reference's {len(margins)} pose(s) with gravity"
           f"{' and viscous friction' if np.any(Fv) else ''} compensated from the delayed state (Kp = omega^2, "
           f"Kd = 2 xi omega, h = {h * 1e3:g} ms, zero-order hold; a total delay of {total * 1e3:.4g} ms)")
    if key == "latency.actuator":
        return total * 1e9 - sensor_steps * sc.typed.period, how
    # the sensor latency delays the loop by whole periods: unstable once ceil(L / h) h + actuator > total
    return float(math.floor((total * 1e9 - lat.actuator) / sc.typed.period + 1e-9) * sc.typed.period), how


def find_margin(scenario: Path, key: str, claim: str, lo, hi, resolution, overrides: list[str] | None = None,
                out_dir: Path = Path("logs/margin"), cache_dir: Path | None = None, progress=None) -> MarginResult:
    """Bisect one scalar scenario key over [lo, hi] to `resolution` for the value at which `claim`
    stops holding."""
    known_check(claim, key="--claim")
    dur = is_duration_key(key)
    base = Scenario.load(scenario, list(overrides or []))  # the scenario must be valid as given
    lo_v = _as_value(lo if lo is not None else ("0ms" if dur else None), dur, "--lo")
    hi_v = _as_value(hi if hi is not None else ("100ms" if dur else None), dur, "--hi")
    res_v = _as_value(resolution if resolution is not None else ("0.5ms" if dur else (hi_v - lo_v) / 64), dur,
                      "--resolution")
    if not hi_v > lo_v:
        raise UserError("expected --hi greater than --lo", key="--hi")
    if not res_v > 0:
        raise UserError("expected a resolution > 0", key="--resolution")
    if (hi_v - lo_v) / res_v > 2 ** MAX_HALVINGS:  # each halving is a run: a bisection of at most that many
        raise UserError(f"a resolution of {resolution} asks for more than {MAX_HALVINGS} halvings of [lo, hi] (each "
                        f"a run): give one of at least (hi - lo) / 2^{MAX_HALVINGS}", key="--resolution")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    probes = []

    def probe(v: float) -> str:
        sets = list(overrides or []) + [f"{key}={_setting(v, dur)}"]
        sc = Scenario.load(scenario, sets)
        label = f"{v / 1e6:g}ms" if dur else f"{v:g}"
        log, _ = run_scenario(sc, out_dir, log_path=out_dir / f"{safe_name(sc.name)}__{safe_name(key)}={label}.mcap",
                              cache_dir=cache_dir)
        rep = validate_log(log)
        r = next((c for c in rep.results if c.check == claim), None)
        if r is None:
            raise UserError(f"the scenario does not check {claim!r} (add it under checks:)", file=str(scenario),
                            key=f"checks.{claim}")
        verdict = "pass" if r.passed else "fail"
        probes.append(Probe(v, verdict, log, r.detail))
        if progress:
            progress(probes[-1], label)
        return verdict

    v_lo, v_hi = probe(lo_v), probe(hi_v)
    pred, how = predicted_margin(base, key)
    result = MarginResult(key, claim, dur, lo_v, hi_v, v_lo, v_hi, probes, pred, how, v_lo != v_hi)
    if v_lo == v_hi:
        return result
    a, b = lo_v, hi_v
    while b - a > res_v:
        mid = 0.5 * (a + b)
        if probe(mid) == v_lo:
            a = mid
        else:
            b = mid
    result.lo, result.hi = a, b
    return result


def find_margins(scenario: Path, key: str, claim: str, lo, hi, resolution, overrides: list[str] | None, out_dir: Path,
                 seeds: int, cache_dir: Path | None = None, progress=None) -> list[MarginResult]:
    """find_margin once per seed (the run's `seed`, which draws the lines' delays and losses unless
    they have their own), each into out_dir/seed<k>: the empirical boundary of a random timing is a
    distribution over seeds."""
    if seeds < 2:
        return [find_margin(scenario, key, claim, lo, hi, resolution, overrides, out_dir, cache_dir, progress)]
    return [find_margin(scenario, key, claim, lo, hi, resolution, list(overrides or []) + [f"seed={k}"],
                        Path(out_dir) / f"seed{k}", cache_dir, progress) for k in range(seeds)]
