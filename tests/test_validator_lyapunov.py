"""The validator's Lyapunov functions (RunData.lyapunov) for every law, against formulas
written here from the chapter with pinocchio's A and C taken directly (the plant's true model,
with the law's gains read from the log), and their closed-form V_dot against the numerical
derivative of V along a smooth run (the hold's effect is far below the tolerance at 1 ms)."""
import numpy as np
import pinocchio as pin
import pytest

from mocosim.controllers.model import RobotModel
from mocosim.controllers.robots import robot_spec
from corpus import LAW_OF, scenario_doc
from mocosim.pipeline.validation import validate as V
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

MODEL = RobotModel(robot_spec("planar2"))


def A(q):
    M = pin.crba(MODEL.model, MODEL.data, q)
    return np.triu(M) + np.triu(M, 1).T


def C(q, v):
    return pin.computeCoriolisMatrix(MODEL.model, MODEL.data, q, v).copy()


def _rd(tmp_path, cache, law, q0=None, dq0=None, **extra):
    doc = scenario_doc(law, "holds", duration=0.3)
    doc["plant"]["friction"] = 0
    if q0 is not None:
        doc["plant"]["q0"] = q0
    if dq0 is not None:
        doc["plant"]["dq0"] = dq0
    doc["controller"].update(extra)
    if law != "pd_gravity":  # tracking; [14.16] is a regulation claim (the corpus's constant goal)
        doc["trajectory"] = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0,
                             "q_offset": [0.3, 0.5]}
    log, res = run_scenario(Scenario(doc, "<lyap>"), tmp_path, cache_dir=cache)
    assert res.completed
    return V.RunData(V.read_log(log))


def _formula(law, rd):
    """(V, V_dot) per sample, from the chapter: written here, not taken from the validator."""
    g = {k: np.asarray(v, float) for k, v in rd.params["controller"].items()}
    q, dq, e, de = rd.q, rd.dq, rd.q_d - rd.q, rd.dq_d - rd.dq
    quad = lambda x, M: float(x @ M @ x)
    Vs, Vd = [], []
    for k in range(len(q)):
        Ak = A(q[k])
        if law == "pd_gravity":      # [14.11], [14.16]
            Vs.append(0.5 * quad(dq[k], Ak) + 0.5 * e[k] @ (g["Kp"] * e[k]))
            Vd.append(-dq[k] @ (g["Kd"] * dq[k]))
        elif law == "paden_panja":   # 1/2 e'^T A e' + 1/2 e^T Kp e, V_dot = -e'^T Kd e'
            Vs.append(0.5 * quad(de[k], Ak) + 0.5 * e[k] @ (g["Kp"] * e[k]))
            Vd.append(-de[k] @ (g["Kd"] * de[k]))
        elif law in ("passivity_reference_velocity", "adaptive_slotine_li", "adaptive_slotine_li_kp"):
            L = g["Lambda"]
            er = de[k] + L * e[k]    # [14.88] / [14.103]
            v, vd = 0.5 * quad(er, Ak), -er @ (g["Kd"] * er)
            if "Kp" in g and law != "adaptive_slotine_li":
                v += 0.5 * e[k] @ (g["Kp"] * e[k])
                vd -= e[k] @ (L * g["Kp"] * e[k])
            Vs.append(v)
            Vd.append(vd)
        elif law == "lyapunov_wen":  # V_dot with the variant's Coriolis term (derived in the validator's docs)
            Vs.append(0.5 * quad(de[k], Ak) + 0.5 * e[k] @ (g["Kp"] * e[k]))
            extra = -quad(de[k], C(q[k], rd.dq_d[k])) if int(g["variant"]) == 71 else quad(de[k], C(q[k], dq[k]))
            Vd.append(-de[k] @ (g["Kd"] * de[k]) + extra)
        elif law in ("computed_torque", "computed_torque_predictive"):
            Kp, Kd = g["omega"] ** 2, 2 * g["xi"] * g["omega"]
            Vs.append(0.5 * de[k] @ de[k] + 0.5 * e[k] @ (Kp * e[k]))
            Vd.append(-de[k] @ (Kd * de[k]))
        else:
            return None
    return np.array(Vs), np.array(Vd)


LAWS = ["pd_gravity", "paden_panja", "passivity_reference_velocity", "lyapunov_wen", "lyapunov_wen_72",
        "computed_torque", "computed_torque_predictive", "adaptive_slotine_li", "adaptive_slotine_li_kp"]


@pytest.mark.parametrize("case", LAWS)
def test_the_validators_v_and_v_dot_are_the_chapters(tmp_path, cache, case):
    law = LAW_OF.get(case, case)
    rd = _rd(tmp_path, cache, case)
    V_, Vdot, y, extra, eq = rd.lyapunov()
    Vf, Vdf = _formula(law, rd)
    if law.startswith("adaptive"):  # + 1/2 chi~^T F chi~ (F = 1/gamma on the adapted entries)
        chi = MODEL.chi()
        chi_hat = rd.field("/controller/chi_hat")[:len(Vf)]
        mask = rd._adapt_mask(len(chi))
        F = np.where(mask, 1.0 / np.broadcast_to(rd.gains["gamma"], chi.shape), 0.0)
        Vf = Vf + 0.5 * np.einsum("ki,i,ki->k", chi - chi_hat, F, chi - chi_hat)
        # the Euler step's allowance: 1/2 dchi^T F dchi + h |p_k+1 - p_k|, p = e_r^T Phi(q, q', q_r', q_r'') chi~
        L = np.asarray(rd.params["controller"]["Lambda"], float)
        e, de = rd.q_d - rd.q, rd.dq_d - rd.dq
        er = de + L * e
        p = np.array([er[k] @ (MODEL.regressor_sl(rd.q[k], rd.dq[k], rd.dq_d[k] + L * e[k], rd.ddq_d[k] + L * de[k])
                               @ (chi - chi_hat[k])) for k in range(len(e))])
        d = np.diff(chi_hat, axis=0)
        expect = 0.5 * np.einsum("ki,i,ki->k", d, F, d) + np.diff(rd.t) * np.abs(np.diff(p))
        assert np.allclose(extra, expect, rtol=1e-9, atol=1e-15) and expect.max() > 0
    assert np.allclose(V_, Vf, rtol=1e-9, atol=1e-12)
    assert np.allclose(Vdot, Vdf, rtol=1e-9, atol=1e-12)
    # the closed form is the derivative of V along the run (the hold adds O(h) only)
    t = rd.t
    num = np.gradient(V_, t)
    scale = np.abs(Vdot).max()
    assert scale > 1e-3 and np.abs(num[5:-5] - Vdot[5:-5]).max() < 0.05 * scale
    # the passive output the hold's allowance uses: e_dot, q_dot or e_r (V_dot's sensitivity to the torque)
    expect_y = {"pd_gravity": rd.dq}.get(law)
    if law in ("passivity_reference_velocity", "adaptive_slotine_li", "adaptive_slotine_li_kp"):
        expect_y = rd.de + np.asarray(rd.params["controller"]["Lambda"]) * rd.e
    elif expect_y is None:
        expect_y = rd.de
    assert np.allclose(y, expect_y, rtol=1e-12, atol=1e-15)


def test_craigs_v_and_v_dot_are_the_chapters(tmp_path, cache):
    """[14.81] V = x^T P x + chi~^T F chi~ with P solving a^T P + P a = -I (solved here by
    Kronecker products), V_dot = -x^T x; the passive output 2 A^-1 b^T P x."""
    rd = _rd(tmp_path, cache, "adaptive_computed_torque", gamma=0.5, xi=0.8, model={"param_error": -0.2})
    V_, Vdot, y, extra, eq = rd.lyapunov()
    g = rd.params["controller"]
    kp, kd = np.asarray(g["omega"], float) ** 2, 2 * np.asarray(g["xi"], float) * np.asarray(g["omega"], float)
    kp, kd = np.broadcast_to(kp, (2,)), np.broadcast_to(kd, (2,))
    P = []
    for j in range(2):
        a = np.array([[0.0, 1.0], [-kp[j], -kd[j]]])
        P.append(np.linalg.solve(np.kron(np.eye(2), a.T) + np.kron(a.T, np.eye(2)), -np.eye(2).reshape(-1)).reshape(2, 2))
    e, de = rd.q_d - rd.q, rd.dq_d - rd.dq
    chi = MODEL.chi()
    chi_hat = rd.field("/controller/chi_hat")[:len(e)]
    F = np.where(rd._adapt_mask(len(chi)), 1.0 / np.broadcast_to(rd.gains["gamma"], chi.shape), 0.0)
    Vf = np.array([sum(np.array([e[k, j], de[k, j]]) @ P[j] @ np.array([e[k, j], de[k, j]]) for j in range(2))
                   + (chi - chi_hat[k]) @ (F * (chi - chi_hat[k])) for k in range(len(e))])
    assert np.allclose(V_, Vf, rtol=1e-9, atol=1e-12)
    assert np.allclose(Vdot, -(e * e).sum(axis=1) - (de * de).sum(axis=1), rtol=1e-12, atol=1e-15)
    bPx = np.array([[P[j][1, 0] * e[k, j] + P[j][1, 1] * de[k, j] for j in range(2)] for k in range(len(e))])
    assert np.allclose(y, [2 * np.linalg.solve(A(q), b) for q, b in zip(rd.q, bPx)], rtol=1e-9, atol=1e-12)
    assert extra.shape == (len(e) - 1,) and np.all(extra >= 0) and extra.max() > 0
    # the Euler step's allowance: dchi^T F dchi + h |change of 2 (A_hat^-1 b^T P x) . Phi(q, q', q'') chi~|,
    # q'' the plant's acceleration under the applied torque (pinocchio's ABA, no friction here)
    data = MODEL.model.createData()
    z = np.zeros(2)
    cross = []
    for k in range(len(e)):
        q, dq = rd.q[k], rd.dq[k]
        ddq = pin.aba(MODEL.model, data, q, dq, rd.tau[k])
        c = chi_hat[k]
        A_hat = np.column_stack([MODEL.regressor(q, z, v) @ c - MODEL.regressor(q, z, z) @ c for v in np.eye(2)])
        cross.append(2 * np.linalg.solve(A_hat, bPx[k]) @ (MODEL.regressor(q, dq, ddq) @ (chi - c)))
    d = np.diff(chi_hat, axis=0)
    assert np.allclose(extra, (d * F * d).sum(axis=1) + np.diff(rd.t) * np.abs(np.diff(cross)), rtol=1e-9, atol=1e-15)


def test_no_block_passivity_without_a_statement(tmp_path, cache):
    """A law the chapter gives no passivity statement for (computed torque), with or without a
    Lyapunov function: not judged, and said so."""
    rd = _rd(tmp_path, cache, "computed_torque")
    assert rd.lyapunov() is not None
    for lyap in (None, rd.lyapunov()):
        res = V._block_passivity({}, rd, lyap, "<p>")
        assert (res.check, res.passed, res.detail) == ("passivity", None,
                                                       "no block passivity statement for law 'computed_torque'")


PASSIVE = ["paden_panja", "paden_panja_filtered", "passivity_reference_velocity", "adaptive_slotine_li",
           "adaptive_slotine_li_kp"]


@pytest.mark.parametrize("law", PASSIVE)
def test_the_block_passivity_integrals_are_the_chapters(tmp_path, cache, law, monkeypatch):
    """[14.64] (and with e~ for [14.68]), its e_r analogue for [14.70], [14.102] for B3: the
    minimum over t of the trapezoid integral of the block's input . output and beta, written here."""
    rd = _rd(tmp_path, cache, law, q0=[0.33, 0.47], dq0=[0.4, -0.3],  # off the reference: V(0), beta > 0
             **({"model": {"param_error": -0.2}} if law.startswith("adaptive") else {}))
    res = V._block_passivity({}, rd, rd.lyapunov(), "<p>")
    label = {"paden_panja": "[14.64], block B2 of [14.58]", "paden_panja_filtered": "[14.64] for [14.68], block B2",
             "passivity_reference_velocity": "the e_r analogue of [14.64] for [14.70]",
             "adaptive_slotine_li": "[14.102], block B3", "adaptive_slotine_li_kp": "[14.102], block B3"}[law]
    assert res.detail.split(": ")[:2] == ["holds" if res.passed else "FAIL", label], res.detail
    if law.startswith("adaptive"):  # B3's output and V(0) need the estimates
        rd2 = V.RunData(V.read_log(rd.log.path))  # its own copy of the log's signals
        rd2.log.signals.pop("/controller/chi_hat")
        assert rd2.lyapunov() is None
        no = V._block_passivity({}, rd2, rd2.lyapunov(), "<p>")
        assert (no.check, no.passed, no.detail) == ("passivity", None, "not judged: the law's Lyapunov function, "
                                                    "whose V(0) sets the tolerance, cannot be computed from this log")
    none = V._block_passivity({}, rd, None, "<p>")  # no Lyapunov function: not judged, and why
    assert none.passed is None and none.detail.startswith("not judged: the law's Lyapunov function")
    loose = V._block_passivity({"tol": 1e6}, rd, rd.lyapunov(), "<p>")  # the scenario's tol replaces the budget
    assert loose.margin == pytest.approx(res.values["min_integral"] + res.values["beta"] + 1e6, rel=1e-12)
    with pytest.raises(V.UserError) as err:
        V._block_passivity({"tol": "x"}, rd, rd.lyapunov(), "<p>")
    assert (err.value.file, err.value.key) == ("<p>", "checks.passivity.tol")
    g = {k: np.asarray(v, float) for k, v in rd.params["controller"].items()}
    t, q, e, de = rd.t, rd.q, rd.q_d - rd.q, rd.dq_d - rd.dq
    A0 = A(q[0])
    if law in ("paden_panja", "paden_panja_filtered"):
        x = e
        if law == "paden_panja_filtered":  # e~' = -Lambda e~ + e', e~(0) = 0 (Euler, as the law)
            x = np.zeros_like(e)
            for k in range(1, len(e)):
                x[k] = x[k - 1] + (t[k] - t[k - 1]) * (-g["Lambda"] * x[k - 1] + de[k - 1])
        y, out, beta = -de, g["Kp"] * x + g["Kd"] * de, 0.5 * de[0] @ A0 @ de[0]
    else:
        er = de + g["Lambda"] * e
        if law == "passivity_reference_velocity":
            y, out, beta = -er, g["Kp"] * e + g["Kd"] * er, 0.5 * er[0] @ A0 @ er[0]
        else:
            chi = MODEL.chi()
            mask = rd._adapt_mask(len(chi))
            F = np.where(mask, 1.0 / np.broadcast_to(g["gamma"], chi.shape), 0.0)
            tilde = (chi - rd.field("/controller/chi_hat")[:len(e)]) * mask
            out = np.array([MODEL.regressor_sl(q[k], rd.dq[k], rd.dq_d[k] + g["Lambda"] * e[k],
                                               rd.ddq_d[k] + g["Lambda"] * de[k]) @ tilde[k] for k in range(len(e))])
            y, beta = -er, 0.5 * tilde[0] @ (F * tilde[0])
    p = (y * out).sum(axis=1)
    w = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])
    assert res.values["beta"] == pytest.approx(beta, rel=1e-9, abs=1e-15)
    assert res.values["min_integral"] == pytest.approx(w.min(), rel=1e-9, abs=1e-15)
    # the block's input and output at every sample, not only the integral's minimum (which sits at
    # t = 0 whenever the integral grows, whatever the output)
    seen = {}
    real = V.C.passivity

    def capture(t_, y_, out_, beta_, tol_, eq_):
        seen.update(y=np.asarray(y_), out=np.asarray(out_))
        return real(t_, y_, out_, beta_, tol_, eq_)

    monkeypatch.setattr(V.C, "passivity", capture)
    V._block_passivity({}, rd, rd.lyapunov(), "<p>")
    assert np.allclose(seen["y"], y, rtol=1e-12, atol=1e-15) and np.allclose(seen["out"], out, rtol=1e-9, atol=1e-12)
    assert np.abs(out).max() > 1e-3  # the output is not trivially zero
    assert res.passed is True and w.max() - w.min() > 1e-7  # the block did exchange energy
    # the tolerance is the run's a priori budget, made from V(0) (not V_dot(0))
    tol, _ = V._lyapunov_budget({}, rd, rd.lyapunov()[0], "<p>", "passivity")
    assert res.margin == pytest.approx(w.min() + beta + tol, rel=1e-9, abs=1e-15)
    if abs(rd.lyapunov()[0][0]) > 1e-6:  # ([14.68]'s V starts at 0: e~(0) = 0 and e_dot(0) = 0)
        assert tol != V._lyapunov_budget({}, rd, rd.lyapunov()[1], "<p>", "passivity")[0]
    with pytest.raises(V.UserError) as err:  # its settings are the check's, named so
        V._block_passivity({"budget": "x"}, rd, rd.lyapunov(), "<p>")
    assert (err.value.file, err.value.key) == ("<p>", "checks.passivity.budget")


@pytest.mark.parametrize("law", ["paden_panja_filtered", "adaptive_slotine_li", "adaptive_computed_torque",
                                 "computed_torque", "lyapunov_wen"])
def test_a_renamed_law_is_judged_as_the_one_it_declares(tmp_path, cache, law):
    """The validator reads a law's knowledge from its class (error signal, passive block, Euler
    allowance, parameter bound, V's unit, the held input, its conditions), never from its name: the
    same class under another name gets every check's verdict, margin and detail, and the same
    conditions. validate.py names no law."""
    import re
    from pathlib import Path

    from mocosim.controllers.registry import LAWS

    extra = {"model": {"param_error": -0.2}} if law.startswith("adaptive") else {}
    rd = _rd(tmp_path, cache, law, q0=[0.33, 0.47], dq0=[0.4, -0.3], **extra)
    rd2 = V.RunData(V.read_log(rd.log.path))
    rd2.cls = type("Renamed", (rd.cls,), {"name": "renamed"})
    rd2.law = "renamed"
    checks = set(rd.cls.claims) | {"passivity", "lyapunov_nonincreasing"}
    for r in (rd, rd2):
        r.results = {c: V._REGISTRY[c].run(c, {}, r, r.lyapunov(), r.e, "<p>") for c in sorted(checks)}
    for c in checks:
        a, b = rd.results[c], rd2.results[c]
        assert (a.passed, a.margin, a.detail.replace(repr(law), "'renamed'")) == (b.passed, b.margin, b.detail), c
    assert any(r.passed is not None for r in rd.results.values())
    assert V.conditions(rd) == V.conditions(rd2)
    for part in ("validate.py", "rundata.py", "adapters.py", "reports.py"):  # the validator and its successors
        src = (Path(V.__file__).parent / part).read_text()
        code = "\n".join(line for line in src.splitlines() if not line.startswith(("from ", "import ")))
        assert not [n for n in LAWS if re.search(rf"\b{re.escape(n)}\b", code)], part
