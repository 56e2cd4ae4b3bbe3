"""Runs built to hold and built to break, for every law with a stability claim (planar2: the
Slotine-Li two-link arm, small and quick). `holds`: the chapter's conditions (exact model, the
period small against the gains, no latency); `breaks`: one condition violated beyond its limit
(a latency beyond the loop's delay margin, gains too high for the period, a model error where
the claim needs an exact model)."""
from __future__ import annotations

import copy

from mocosim.pipeline.scenario.load import set_dotted

REGULATE = {"kind": "constant", "q_goal": [0.3, 0.5]}
TRACK = {"kind": "sines", "amplitude": [[0.3, 0.4], [0, 0], [0, 0]], "omega": 3.0}

# law -> (controller, trajectory, what breaks it (scenario overrides), claims that must fail when broken)
LAW_CASES = {
    "pd_gravity": ({"Kp": [400, 200], "Kd": [80, 30]}, REGULATE, {"latency.actuator": "60ms"},
                   ("lyapunov_nonincreasing", "vdot_bound", "converges")),
    "computed_torque": ({"omega": 20, "xi": 1}, REGULATE, {"latency.actuator": "40ms"},
                        ("error_dynamics", "exponential_rate", "converges")),
    "computed_torque_position": ({"omega": 20, "xi": 1}, REGULATE, {"latency.actuator": "40ms"}, ("converges",)),
    "computed_torque_predictive": ({"omega": 20, "xi": 1}, REGULATE, {"latency.actuator": "40ms"},
                                   ("error_dynamics", "exponential_rate", "converges")),
    "paden_panja": ({"Kp": [400, 200], "Kd": [80, 30]}, TRACK, {"latency.actuator": "60ms"},
                    ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity")),
    "paden_panja_filtered": ({"Kp": [400, 200], "Kd": [80, 30]}, TRACK, {"latency.actuator": "60ms"},
                             ("lyapunov_nonincreasing", "vdot_bound", "passivity")),
    "passivity_reference_velocity": ({"Kd": [80, 30], "Lambda": 10}, TRACK, {"latency.actuator": "60ms"},
                                     ("lyapunov_nonincreasing", "vdot_bound", "converges", "passivity")),
    "lyapunov_wen": ({"Kp": [400, 200], "Kd": [80, 30]}, TRACK, {"latency.actuator": "60ms"},
                     ("lyapunov_nonincreasing", "vdot_bound", "converges")),
    "lyapunov_wen_72": ({"Kp": [400, 200], "Kd": [80, 30], "variant": 72}, TRACK, {"latency.actuator": "60ms"},
                        ("lyapunov_nonincreasing", "vdot_bound", "converges")),
    "adaptive_computed_torque": ({"omega": 20, "xi": 1}, TRACK, {"latency.actuator": "60ms"},
                                 ("lyapunov_nonincreasing", "vdot_bound", "converges")),
    "adaptive_slotine_li": ({"Kd": [80, 30], "Lambda": 10, "gamma": 0.5, "adapt": 2}, TRACK,
                            {"latency.actuator": "60ms"}, ("lyapunov_nonincreasing", "converges")),
    "adaptive_slotine_li_kp": ({"Kd": [80, 30], "Kp": [400, 200], "Lambda": 10, "gamma": 0.5, "adapt": 2}, TRACK,
                               {"latency.actuator": "60ms"}, ("lyapunov_nonincreasing", "vdot_bound", "converges")),
    "adaptive_desired_compensation": ({"Kd": [80, 30], "Kp": [400, 200], "Lambda": 10, "gamma": 0.5, "adapt": 2},
                                      TRACK, {"latency.actuator": "60ms"}, ("converges",)),
}

LAW_OF = {"lyapunov_wen_72": "lyapunov_wen"}  # corpus cases that are a variant of a law


def scenario_doc(law: str, kind: str = "holds", duration: float = 3.0) -> dict:
    """kind: holds, breaks (the break of LAW_CASES), or breaks_early: the same break caught
    while the run still completes (1 s, wide guards), so that each check must see the
    violation in the signals themselves, not through the ended-early rule."""
    ctrl, traj, breaks, _ = LAW_CASES[law]
    if kind == "breaks_early":
        doc = scenario_doc(law, "breaks", 1.0)
        doc["guards"] = {"plant.q": 1e4, "plant.dq": 1e6}
        return doc
    doc = {"name": f"corpus_{law}_{kind}", "robot": "planar2", "period": "1ms", "duration": duration,
           "plant": {"q0": [0.35, 0.55]}, "controller": {"law": LAW_OF.get(law, law), **copy.deepcopy(ctrl)},
           "trajectory": copy.deepcopy(traj), "latency": {"initial": "first"},
           "checks": {"converges": {"eps": 1e-2, "t_settle": duration / 2}}}
    if kind == "breaks":
        for key, value in breaks.items():
            set_dotted(doc, key, value)
    return doc
