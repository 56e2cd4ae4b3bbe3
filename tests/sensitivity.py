"""The sensitivity corpus: for each claim, the smallest actuator latency (in periods), controller
model error (%) and unknown payload (kg) at which it fails, found by bisection on real runs, beside
what an independent computation predicts (the linear sampled recursion of the loop with the delay,
the first-order perturbation of [14.28] along the chapter's solution, the steady state of [14.28]).
Nothing here calls the validator's tolerance code: the predictions are written from the
equations, with the validator's documented tolerances (docs/checks.md) as their thresholds.

    python tests/sensitivity.py        # runs the corpus, rewrites the table in docs/checks.md

tests/test_sensitivity.py runs it too, keeps the table current and holds each measured value to
its prediction.
"""
from __future__ import annotations

import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "checks.md"
START, END = "<!-- sensitivity:start -->", "<!-- sensitivity:end -->"

# the validator's documented tolerances (docs/checks.md), the thresholds of the predictions
HOLD_FACTOR, HOLD_FLOOR, RATE_MARGIN = 0.5, 1e-8, 0.8


@dataclass(frozen=True)
class Degradation:
    key: str          # the scenario key varied
    what: str         # its column in the table
    hi: float         # the end of the range (ns for the latency)
    resolution: float # absolute (ns) for the latency; relative (the bisection in log scale) otherwise
    unit: str

    @property
    def relative(self) -> bool:
        return self.unit != "periods"


LATENCY = Degradation("latency.actuator", "actuator latency", 40e6, 0.05e6, "periods")
MODEL = Degradation("controller.model.param_error", "model error", 1.0, 0.02, "%")
PAYLOAD = Degradation("plant.model.payload.mass", "unknown payload", 10.0, 0.02, "kg")
LOWEST = 1e-5  # the relative bisections start from hi * LOWEST


@dataclass(frozen=True)
class Case:
    scenario: str
    claims: tuple[str, ...]
    degradations: tuple[Degradation, ...]


CASES = (Case("planar2_computed_torque.yaml", ("error_dynamics", "exponential_rate", "converges"),
              (LATENCY, MODEL, PAYLOAD)),
         Case("panda_pd_gravity.yaml", ("lyapunov_nonincreasing", "vdot_bound", "converges"),
              (Degradation("latency.actuator", "actuator latency", 10e6, 0.05e6, "periods"), MODEL, PAYLOAD)))


# ---- the runs: bisection on the verdicts ------------------------------------------------------------
class Prober:
    """Runs a case's scenario at a value of one key and validates it; each run once."""

    def __init__(self, out: Path, cache: Path | None):
        self.out, self.cache, self.memo = Path(out), cache, {}

    def verdicts(self, scenario: str, key: str, value: float) -> dict[str, bool | None]:
        from mocosim.pipeline.run import run_scenario
        from mocosim.pipeline.scenario.expand import Scenario
        from mocosim.pipeline.validation.validate import validate_log

        if (scenario, key, value) not in self.memo:
            setting = f"{int(round(value))}ns" if key.startswith("latency") else repr(float(value))
            sets = [f"{key}={setting}"] + (["latency.initial=first"] if key.startswith("latency") else [])
            sc = Scenario.load(ROOT / "scenarios" / scenario, sets)
            name = f"{Path(scenario).stem}__{key}={value:.6g}.mcap"
            log, _ = run_scenario(sc, self.out, log_path=self.out / name, cache_dir=self.cache)
            rep = validate_log(log)
            self.memo[(scenario, key, value)] = {r.check: r.passed for r in rep.results}
        return self.memo[(scenario, key, value)]

    def threshold(self, case: Case, claim: str, d: Degradation) -> float | None:
        """The smallest value (to d.resolution) at which `claim` fails; None: it holds up to d.hi."""
        if self.verdicts(case.scenario, d.key, 0.0)[claim] is not True:
            raise AssertionError(f"{case.scenario}: {claim} does not hold undegraded")
        if self.verdicts(case.scenario, d.key, d.hi)[claim] is not False:
            return None
        lo, hi = (d.hi * LOWEST, d.hi) if d.relative else (0.0, d.hi)
        if d.relative and self.verdicts(case.scenario, d.key, lo)[claim] is False:
            return lo
        while (hi / lo > 1 + d.resolution) if d.relative else (hi - lo > d.resolution):
            mid = _round(math.sqrt(lo * hi) if d.relative else 0.5 * (lo + hi), d)
            if mid in (lo, hi):
                break
            lo, hi = (mid, hi) if self.verdicts(case.scenario, d.key, mid)[claim] is True else (lo, mid)
        return hi


def _round(v: float, d: Degradation) -> float:
    """Probe values on a grid (a tenth of the resolution: whole nanoseconds for a latency; 4
    significant digits otherwise), so that the table is made of the same runs every time."""
    if d.relative:
        return float(f"{v:.4g}")
    step = d.resolution / 10
    return float(round(v / step) * step)


# ---- the independent predictions ------------------------------------------------------------------
def _setup(scenario: str):
    from mocosim.pipeline.scenario.expand import Scenario
    from mocosim.controllers.model import RobotModel

    sc = Scenario.load(ROOT / "scenarios" / scenario)
    h = sc.typed.period * 1e-9
    t = np.arange(int(round(sc.typed.duration / sc.typed.period)) + 1) * h
    q0 = sc.resolved["plant"]["q0"]
    q_d = sc.resolved["trajectory"]["q_goal"]
    checks = sc.typed.checks or {}
    return sc, RobotModel(sc.spec), t, h, q0, q_d, checks


def _closed_form(t, e0, omega, xi):
    """e(t) of e'' + 2 xi omega e' + omega^2 e = 0 from (e0, 0), per joint, by the roots."""
    out = []
    for a in e0:
        if abs(xi - 1) < 1e-12:
            out.append(a * (1 + omega * t) * np.exp(-omega * t))
        else:
            r = np.roots([1, 2 * xi * omega, omega * omega])
            c2 = -a * r[0] / (r[1] - r[0])
            c1 = a - c2
            out.append(np.real(c1 * np.exp(r[0] * t) + c2 * np.exp(r[1] * t)))
    return np.array(out).T


def delayed_ct_errors(t, e0, omega, xi, delay: float, M=None):
    """The error of computed torque's double integrator (regulation: e'' = -M w, w = Kd e' + Kp e
    computed at t_k, arriving at t_k + delay, the first command held before it arrives), integrated
    exactly piece by piece of constant input. M = A^-1 A_hat is [14.28] at rest at the goal with the
    velocity terms left out (second order in e'): (1 + p) I for a model whose bodies are all scaled
    by 1 + p, (A + m dA)^-1 A for a payload m the model lacks; I for an exact model. Written from the
    master's semantics (docs/scenarios.md), not from the validator."""
    Kp, Kd = omega * omega, 2 * xi * omega
    h = float(t[1] - t[0])
    d = int(math.floor(delay / h + 1e-9))
    f = delay - d * h
    f = 0.0 if f < 1e-9 * h else f
    e, de = np.empty((len(t), len(e0))), np.empty((len(t), len(e0)))
    e[0], de[0] = e0, 0.0
    M = np.eye(len(e0)) if M is None else np.asarray(M, float)
    sent = []
    for k in range(len(t) - 1):
        sent.append(M @ (Kd * de[k] + Kp * e[k]))
        x, v = e[k], de[k]
        for w, tau in ((sent[max(0, k - d - 1)], f), (sent[max(0, k - d)], h - f)):
            x, v = x + tau * v - 0.5 * tau * tau * w, v - tau * w
        e[k + 1], de[k + 1] = x, v
    return e


def _fit(t, e, floor):
    from mocosim.pipeline.validation.checks import exponential_rate  # the estimator only, on the model's signal

    return exponential_rate(t, e, 0.0, floor=floor).values["rate"]


def _bisect(fails, lo: float, hi: float, resolution: float) -> float | None:
    if not fails(hi):
        return None
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fails(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def _ct_predictions(scenario: str) -> dict:
    sc, model, t, h, q0, q_d, checks = _setup(scenario)
    omega, xi = float(np.ravel(sc.resolved["controller"]["omega"])[0]), float(np.ravel(sc.resolved["controller"]["xi"])[0])
    e0 = q_d - q0
    chapter = _closed_form(t, e0, omega, xi)
    ideal = delayed_ct_errors(t, e0, omega, xi, 0.0)
    hold = float(np.abs(ideal - chapter).max())
    tol = HOLD_FACTOR * hold + HOLD_FLOOR
    floor = (1 + HOLD_FACTOR) * hold + HOLD_FLOOR
    required = RATE_MARGIN * _fit(t, chapter, floor)
    conv = checks.get("converges") or {}
    eps, t_settle = float(conv.get("eps", 1e-2)), float(conv.get("t_settle", t[-1] / 2))
    late = t >= t_settle - 1e-12
    A = model.A(q_d)
    dA = model.with_payload(1.0).A(q_d) - A
    runs = {"actuator latency": lambda L: delayed_ct_errors(t, e0, omega, xi, L),
            "model error": lambda p: delayed_ct_errors(t, e0, omega, xi, 0.0, (1 + p) * np.eye(len(e0))),
            "unknown payload": lambda m: delayed_ct_errors(t, e0, omega, xi, 0.0, np.linalg.solve(A + m * dA, A))}
    res = {"actuator latency": 1e-6 * h, "model error": 1e-4, "unknown payload": 1e-4}
    his = {"actuator latency": 40e-3, "model error": 1.0, "unknown payload": 10.0}
    how = {"actuator latency": "the linear sampled recursion with the delay",
           "model error": "[14.28] at the goal: the gains scaled by 1 + p, sampled",
           "unknown payload": "[14.28] at the goal: M = (A + m dA)^-1 A on w, sampled"}
    out = {}
    for what, run in runs.items():
        claims = {"error_dynamics": lambda x: float(np.abs(run(x) - ideal).max()) > tol,
                  "exponential_rate": lambda x: _fit(t, run(x), floor) < required,
                  "converges": lambda x: float(np.abs(run(x)[late]).max()) > eps}
        for claim, fails in claims.items():
            out[(claim, what)] = (_bisect(fails, 0.0, his[what], res[what]), how[what])
    out = {k: ((v * 1e9 if k[1] == "actuator latency" and v is not None else v), how) for k, (v, how) in out.items()}
    return out


def _pd_predictions(scenario: str) -> dict:
    """PD + gravity: its converges claim against the steady state of the gravity the law gets wrong
    (Kp e = Q - Q_hat at rest, to first order at q_d) and against the linearised delayed loop."""
    sc, model, t, h, q0, q_d, checks = _setup(scenario)
    Kp, Kd = (np.asarray(sc.resolved["controller"][k], float) for k in ("Kp", "Kd"))
    conv = checks.get("converges") or {}
    eps, t_settle = float(conv.get("eps", 1e-2)), float(conv.get("t_settle", t[-1] / 2))
    Q = model.Q(q_d)
    dQ = model.with_payload(1.0).Q(q_d) - Q
    out = {("converges", "model error"): (eps / float(np.abs(Q / Kp).max()),
                                          "steady state of the law's gravity error: Kp e = -p Q(q_d)"),
           ("converges", "unknown payload"): (eps / float(np.abs(dQ / Kp).max()),
                                              "steady state of the payload's gravity: Kp e = dQ(q_d)")}
    # the delayed loop linearised at q_d: A d'' = (G - Kp) d_del - Kd d'_del - G d (all of the law delayed)
    n = model.n
    A = model.A(q_d)
    G = np.array([(model.Q(q_d + 1e-6 * v) - model.Q(q_d - 1e-6 * v)) / 2e-6 for v in np.eye(n)]).T
    Ainv = np.linalg.inv(A)

    def settles_above(L):
        d = int(math.floor(L / h + 1e-9))
        f = L - d * h
        x, v = q0 - q_d, np.zeros(n)
        sent, worst = [], 0.0
        for k in range(len(t) - 1):
            sent.append((G - np.diag(Kp)) @ x - Kd * v)
            for u, tau in ((sent[max(0, k - d - 1)], f), (sent[max(0, k - d)], h - f)):
                sub = max(1, int(math.ceil(tau / (h / 8))))
                dt = tau / sub
                for _ in range(sub):  # RK4 of the linear plant under the held command
                    def fx(x_, v_):
                        return v_, Ainv @ (u - G @ x_)
                    a1, b1 = fx(x, v)
                    a2, b2 = fx(x + 0.5 * dt * a1, v + 0.5 * dt * b1)
                    a3, b3 = fx(x + 0.5 * dt * a2, v + 0.5 * dt * b2)
                    a4, b4 = fx(x + dt * a3, v + dt * b3)
                    x, v = x + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4), v + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            if t[k + 1] >= t_settle - 1e-12:
                worst = max(worst, float(np.abs(x).max()))
        return worst > eps

    out[("converges", "actuator latency")] = (
        None if not settles_above(10e-3) else _bisect(settles_above, 0.0, 10e-3, 0.01e-3) * 1e9,
        "the loop linearised at q_d with every term delayed")
    for claim in ("lyapunov_nonincreasing", "vdot_bound"):
        for what in ("actuator latency", "model error", "unknown payload"):
            out[(claim, what)] = (None, "")  # no closed form for the first increase beyond the hold's bound
    return out


def predictions(case: Case) -> dict:
    return _ct_predictions(case.scenario) if "computed_torque" in case.scenario else _pd_predictions(case.scenario)


# ---- the table ------------------------------------------------------------------------------------------
def _fmt(value: float | None, d: Degradation, period_ns: float) -> str:
    if value is None:
        return f"holds to {_fmt(d.hi, d, period_ns)}"
    if d.unit == "periods":
        return f"{value / period_ns:.3g} periods"
    if d.unit == "%":
        return f"{100 * value:.3g} %"
    return f"{value:.3g} kg"


def corpus(out: Path, cache: Path | None = None) -> list[dict]:
    """Every (case, claim, degradation): the measured threshold and the prediction."""
    from mocosim.pipeline.scenario.expand import Scenario

    prober = Prober(out, cache)
    rows = []
    for case in CASES:
        period = Scenario.load(ROOT / "scenarios" / case.scenario).typed.period
        pred = predictions(case)
        for claim in case.claims:
            for d in case.degradations:
                p, how = pred[(claim, d.what)]
                rows.append({"scenario": case.scenario, "claim": claim, "degradation": d.what, "unit": d.unit,
                             "measured": prober.threshold(case, claim, d), "predicted": p, "how": how,
                             "resolution": d.resolution, "hi": d.hi, "period_ns": period, "deg": d})
    return rows


def table(rows: list[dict]) -> str:
    lines = [START, "", "| scenario | claim | degradation | fails from (runs, bisected) | predicted | predicted by |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["deg"]
        predicted = "" if r["predicted"] is None and not r["how"] else _fmt(r["predicted"], d, r["period_ns"])
        lines.append(f"| `{r['scenario']}` | `{r['claim']}` | {r['degradation']} | "
                     f"{_fmt(r['measured'], d, r['period_ns'])} | {predicted or '—'} | {r['how'] or '—'} |")
    return "\n".join(lines + ["", END])


def write(text: str, doc: Path = DOC) -> None:
    page = doc.read_text()
    a, b = page.index(START), page.index(END) + len(END)
    doc.write_text(page[:a] + text + page[b:])


def current(doc: Path = DOC) -> str:
    page = doc.read_text()
    return page[page.index(START):page.index(END) + len(END)]


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "tests"))
    with tempfile.TemporaryDirectory() as tmp:
        write(table(corpus(Path(tmp))))
    print(f"wrote the sensitivity table into {DOC}")
