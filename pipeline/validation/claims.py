"""Where each check of each law comes from: the chapter's claim (its equation, its words, its
conditions) or an expectation of this project. A law's default checks (`Law.claims`) are
exactly its chapter claims plus `bounded`, the condition that the chapter's model holds (no
torque saturation, finite signals); anything else a scenario asks for under `checks:` is
labelled a project expectation. `docs/claims.md` is generated from this table
(`python -m mocosim.pipeline.validation.claims > docs/claims.md`; a test keeps the two equal).

Book: W. Khalil and E. Dombre, Modeling, Identification and Control of Robots, ch. 14.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Claim:
    """One claim of the chapter: its equations, what it says, what it needs; `derived` names where
    this project derives a statement the chapter only cites (its label is then 'project derivation')."""
    where: str        # equation numbers
    says: str         # the chapter's statement, in its words where possible
    conditions: str   # what the statement needs
    derived: str = "" # a project derivation: where it is derived (docs, docstring)


BOUNDED = Claim("[14.1]", "the model the proofs use: joint torques as commanded (no saturation), finite signals; "
                "for the adaptive laws V non-increasing bounds the parameter error, 1/2 chi~^T F chi~ <= V(0)",
                "torque within the robot's limits; |e| <= pi")
_PD = Claim("[14.11]-[14.16]", "V = E + 1/2 e^T Kp e, V_dot = -q_dot^T Kd q_dot <= 0 [14.16]; by La Salle's invariant "
            "set theorem (the paragraph after [14.16]) the equilibrium (e = 0, q_dot = 0) is asymptotically stable",
            "regulation (q_d constant), Kp, Kd > 0 diagonal, no friction "
            "needed (it only adds dissipation), exact gravity compensation Q(q)")
_PD_D = Claim("[14.55]-[14.56]", "with Q(q_d) instead of Q(q) the system is still asymptotically stable if "
              "Kp_j > ||dQ(q)/dq|| (V = E + U* of [14.55])", "Kp_j > ||dQ/dq|| (2-norm) over the workspace")
_CT = Claim("[14.22]-[14.26]", "with perfect modelling the error obeys e'' + Kd e' + Kp e = 0 [14.25], decoupled, "
            "with Kp = omega^2, Kd = 2 xi omega [14.26]: e -> 0 exponentially", "exact model (A_hat = A, H_hat = H), "
            "no disturbance")
_CT_POS = Claim("[14.29]-[14.30]", "q'' + Kd q' + Kp q = Kp q_d [14.30], decoupled: \"the solution q(t) is "
                "globally exponentially stable\" (for a constant q_d, e = q_d - q obeys [14.25])", "exact model; "
                "regulation (q_d constant) for the error dynamics")
_CT_PRED = Claim("[14.31]", "with exact modelling [14.31] linearises and decouples the equations as [14.22] does "
                 "(the error equation [14.25])", "exact model, A_hat(q) = A_hat(q_d), H_hat(q, q_dot) = H_hat(q_d, q_dot_d)")
_TASK_CT = Claim("[14.33]-[14.36]", "the task error obeys the decoupled linear equation [14.36] (for a redundant "
                 "robot with a generalized inverse, in non-singular configurations)", "exact model, J non-singular")
_NULL = Claim("[14.36] NOTE", "for a redundant robot \"the homogeneous term of the generalized inverse must be chosen "
              "appropriately in order to avoid self joint motions in the null space of J\": the self motion "
              "(I - J^+ J) q_dot dies out", "a redundant arm (more joints than task coordinates); the law's "
              "null-space term (Kn, Dn > 0) is the homogeneous term the NOTE asks for: without it the check fails")
_PP = Claim("[14.57]-[14.65]", "block B2 is passive: integral of -e_dot^T tau >= -1/2 e_dot(0)^T A e_dot(0) [14.64]; "
            "H(s) = Kd + Kp/s is positive real [14.65]: e is bounded; [Paden 88] proves asymptotic stability "
            "(footnote 2)", "no friction, exact A, C, Q; Kp, Kd > 0")
_PPF = Claim("[14.66]-[14.68]", "H(s) = Kd + Kp (sI + Lambda)^-1 strictly positive real: e~ -> 0 and e_dot -> 0, "
             "\"but unfortunately we cannot conclude that e -> 0\"", "no friction, exact model, Lambda > 0")
_SL = Claim("[14.69]-[14.70]", "e is a state of the feedforward chain: e -> 0; B2 passive in e_r (the analogue of "
            "[14.64]); with [14.103] (no parameter error) V_dot = -e_r^T Kd e_r - e^T Lambda Kp e [14.104]",
            "friction compensated or neglected, exact model; A_dot - 2C skew-symmetric")
_WEN = Claim("[14.71]-[14.73]", "[Wen 88] gives exponential stability demonstrations of these laws (U* = 1/2 e^T Kp e)",
             "exact model, Kp, Kd > 0")
_WEN_V = Claim("[14.71]-[14.72]", "the stability of these laws is shown \"with the definition of a suitable Lyapunov "
               "function\" [Wen 88], which the chapter does not give: V = 1/2 e_dot^T A e_dot + U* decreases, V_dot = "
               "-e_dot^T Kd e_dot - e_dot^T C(q, q_dot_d) e_dot under [14.71], -e_dot^T Kd e_dot + e_dot^T C(q, q_dot) "
               "e_dot under [14.72] ([14.73] needs Wen's cross term and gain conditions the chapter does not give: not "
               "checked)", "exact model, no friction; Kd + sym C(q, q_dot_d) > 0 ([14.71]) or Kd - sym C(q, q_dot) > 0 "
               "([14.72]) along the run", derived="WenLyapunov.lyapunov in controllers/lyapunov.py (from each "
               "variant's closed-loop error equation and the skew symmetry of A_dot - 2C); docs/laws.md")
_CRAIG = Claim("[14.74]-[14.85]", "V = x^T P x + chi~^T Lambda chi~, V_dot = -x^T F x <= 0 [14.85]: e -> 0, e_dot -> 0, "
               "globally asymptotically stable", "the joint accelerations measured; the inverse of A_hat bounded")
_SLA = Claim("[14.86]-[14.97]", "V of [14.88], V_dot = -e_r^T Kd e_r <= 0 [14.97]: stable; e -> 0 by Barbalat's lemma",
             "no friction (or in the regressor); F > 0")
_B3 = Claim("[14.100]-[14.102]", "block B3 is passive: integral of -e_r^T Phi chi~ >= -1/2 chi~(0)^T F chi~(0)",
            "the adaptation law [14.96], F symmetric positive definite")
_SLKP = Claim("[14.98]-[14.104]", "V of [14.103], V_dot = -e_r^T Kd e_r - e^T Lambda Kp e <= 0 [14.104]: globally "
              "asymptotically stable", "no friction (or in the regressor); F > 0, Kp, Kd, Lambda > 0")

# law -> check -> the chapter's claim it checks
CHAPTER: dict[str, dict[str, Claim]] = {
    "pid": {},
    "pd_gravity": {"lyapunov_nonincreasing": _PD, "vdot_bound": _PD, "converges": _PD},
    "task_pid": {},
    "computed_torque": {"error_dynamics": _CT, "exponential_rate": _CT, "converges": _CT},
    "computed_torque_position": {"error_dynamics": _CT_POS, "exponential_rate": _CT_POS, "converges": _CT_POS},
    "computed_torque_predictive": {"error_dynamics": _CT_PRED, "exponential_rate": _CT_PRED, "converges": _CT_PRED},
    "task_computed_torque": {"error_dynamics": _TASK_CT, "exponential_rate": _TASK_CT, "converges": _TASK_CT,
                             "null_space_motion": _NULL},
    "paden_panja": {"lyapunov_nonincreasing": _PP, "vdot_bound": _PP, "converges": _PP, "passivity": _PP},
    "paden_panja_filtered": {"lyapunov_nonincreasing": _PPF, "vdot_bound": _PPF, "converges": _PPF,
                             "passivity": _PPF},
    "passivity_reference_velocity": {"lyapunov_nonincreasing": _SL, "vdot_bound": _SL, "converges": _SL,
                                     "passivity": _SL},
    "lyapunov_wen": {"lyapunov_nonincreasing": _WEN_V, "vdot_bound": _WEN_V, "converges": _WEN,
                     "exponential_rate": _WEN},
    "adaptive_computed_torque": {"lyapunov_nonincreasing": _CRAIG, "vdot_bound": _CRAIG, "converges": _CRAIG},
    "adaptive_slotine_li": {"lyapunov_nonincreasing": _SLA, "vdot_bound": _SLA, "converges": _SLA,
                            "passivity": _B3},
    "adaptive_slotine_li_kp": {"lyapunov_nonincreasing": _SLKP, "vdot_bound": _SLKP, "converges": _SLKP,
                               "passivity": _B3},
    "adaptive_desired_compensation": {},
}
# the same checks under a variant of the law, with their own conditions
VARIANTS = {"pd_gravity": {"gravity_at_desired: 1": _PD_D}}
# claims that hold for the robot itself, whatever the law ([14.44]-[14.45]); the skew symmetry of A_dot - 2C
# ([14.15], [14.62]) is a property of the model, not of a run: tests/test_model.py tests it
ROBOT = {"energy_balance": Claim("[14.44]-[14.45]", "H(t) - H(0) = integral of q_dot^T Gamma (minus friction losses)",
                                 "the plant's own energy identity")}
# chapter claims a law does not check by default, with why (a scenario asks for them under checks:)
OPT_IN = {"lyapunov_wen": {"exponential_rate": "the chapter cites [Wen 88]'s exponential stability but gives no rate: "
                                               "judged only with a rate the scenario gives (checks.exponential_rate.rate)"}}
# expectations of this project for laws the chapter gives no proof for (opt-in, labelled)
PROJECT = {
    "pid": {"converges": "the chapter gives a tuning ([14.10]), not a proof", "no_overshoot":
            "the triple pole [14.10] alone does not overshoot; with the zeros of [14.7] a step does (20.6%)"},
    "task_pid": {"converges": "no claim in the chapter (Figure 14.2)"},
    "adaptive_desired_compensation": {"converges": "the cited paper's gain conditions are not given in the chapter"},
}


def chapter_claim(law: str, check: str, gains: dict | None = None) -> Claim | None:
    """The chapter's claim a check of a law stands for (the variant's, when the gains select one)."""
    if law == "pd_gravity" and gains is not None and int(gains.get("gravity_at_desired", 0)) and \
            check in CHAPTER["pd_gravity"]:
        return _PD_D
    return CHAPTER.get(law, {}).get(check)


def provenance(law: str, check: str, gains: dict | None = None) -> str:
    """A short label for the reports: 'chapter [14.104]', 'project derivation [14.71]-[14.72]' (a
    statement the chapter cites but does not derive), 'robot [14.45]', 'condition [14.1]' or
    'project expectation'."""
    c = chapter_claim(law, check, gains)
    if c is not None:
        return f"{'project derivation' if c.derived else 'chapter'} {c.where}"
    from mocosim.controllers.registry import LAWS

    if check != "bounded" and law not in CHAPTER and law in LAWS and check in LAWS[law].claims:
        return f"law package {LAWS.origin[law]}"  # an installed law's own claim
    if check == "bounded":
        return f"condition {BOUNDED.where}"
    if check in ROBOT:
        return f"robot {ROBOT[check].where}"
    return "project expectation"


def is_claim(source: str) -> bool:
    """Whether a provenance label is a claim about the law (the chapter's, or the project's
    derivation of one the chapter cites): its conditions apply to it."""
    return source.startswith(("chapter", "project derivation", "declared", "law package"))


def suite_runs() -> dict[str, list[tuple[str, str]]]:
    """law -> [(gate run, what it expects)] from the repository's scenarios/suite.yaml (next to
    pipeline/, or to mocosim/ in the installed layout; none in an installed wheel)."""
    import yaml

    here = Path(__file__).resolve().parent
    path = next((p / "scenarios" / "suite.yaml" for p in here.parents[1:4]  # the repository, or the
                 if (p / "scenarios" / "suite.yaml").is_file()), None)       # installed layout's root
    if path is None:
        return {}
    out: dict[str, list[tuple[str, str]]] = {}
    for entry in yaml.safe_load(path.read_text())["runs"]:
        doc = yaml.safe_load((path.parent / entry["scenario"]).read_text())
        law = (entry.get("set") or {}).get("controller.law") or doc.get("controller", {}).get("law")
        name = entry.get("name") or doc.get("name") or Path(entry["scenario"]).stem
        expect = entry.get("expect") or {}
        fails = [k for k, v in expect.items() if v == "fail"]
        skips = [k for k, v in expect.items() if v == "skip"]
        parts = (["built to fail: " + ", ".join(fails)] if fails else []) + \
            (["not applicable or not judged: " + ", ".join(skips)] if skips else [])
        what = "; ".join(parts) or "every claim holds"
        if expect.get("claims") == "none":
            what += "; no claim judged"
        if entry.get("initial_states"):
            what += f" (from {entry['initial_states']['count']} seeded initial states)"
        out.setdefault(law, []).append((name, what))
    return out


def reference() -> str:
    """docs/claims.md: law -> the chapter's statement with its conditions -> the checks, their
    tolerances, and the scenarios that pass and the ones built to fail."""
    from mocosim.controllers.registry import BUILTIN_LAWS as LAWS  # the installed packages' laws: their own docs

    lines = ["# Claims reference", "",
             "Generated by `python -m mocosim.pipeline.validation.claims` from `pipeline/validation/claims.py`; "
             "a test keeps it equal to the code.",
             "Book: W. Khalil and E. Dombre, *Modeling, Identification and Control of Robots*, chapter 14.",
             "Every law's default checks are its chapter claims plus `bounded` (the model's condition: no torque",
             "saturation). Other checks a scenario asks for are labelled *project expectation* in the reports.",
             "Tolerances: README, \"Checks\" (all a priori). Built to pass and to fail: `tests/corpus.py`,",
             "`tests/test_soundness.py`, `scenarios/suite.yaml`.", ""]
    for name, cls in LAWS.items():
        lines += [f"## `{name}` {cls.equations}", ""]
        claims = CHAPTER.get(name, {})
        if not claims:
            lines += ["The chapter makes no stability claim for this law.", ""]
        seen = []
        for c in claims.values():
            if c not in seen:
                seen.append(c)
        for c in seen:
            checks = ", ".join(f"`{k}`" for k, v in claims.items() if v is c)
            lines += [f"- {c.where}: {c.says}.", f"  Conditions: {c.conditions}.", f"  Checks: {checks}."]
            if c.derived:
                lines.append(f"  Project derivation (labelled so in the reports): {c.derived}.")
        for variant, c in VARIANTS.get(name, {}).items():
            lines += [f"- With `{variant}`, {c.where}: {c.says}.", f"  Conditions: {c.conditions}."]
        lines.append(f"- Default checks: {', '.join(f'`{k}`' for k in dict.fromkeys(cls.claims + ('bounded',)))}.")
        for check, why in OPT_IN.get(name, {}).items():
            lines.append(f"- Chapter claim, opt-in: `{check}`: {why}.")
        for check, why in PROJECT.get(name, {}).items():
            lines.append(f"- Project expectation (opt-in): `{check}`: {why}.")
        runs = suite_runs().get(name, [])
        if runs:
            lines.append("- In the gate (`scenarios/suite.yaml`):")
            lines += [f"  - `{run}`: {expect}" for run, expect in runs]
        lines.append("")
    lines += ["## Whatever the law", ""]
    for check, c in ROBOT.items():
        lines.append(f"- `{check}` {c.where}: {c.says} ({c.conditions}).")
    lines.append(f"- `bounded` {BOUNDED.where}: {BOUNDED.says} ({BOUNDED.conditions}).")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(reference(), end="")
