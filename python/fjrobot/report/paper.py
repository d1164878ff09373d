"""The paper's numbers (its section 4 text; nothing else is stored) and the report's scenarios."""

from __future__ import annotations

from dataclasses import dataclass

PAPER = {
    "S1": {
        "max_e": [0.049, -0.069, 0.007, 0.005],
        "max_i": [0.61, 0.53, -3.7, 0.003],
        "source": "Simulation 1, section 4 (Figs. 5, 7)",
    },
    "S2": {
        "max_e": [0.25, 0.23, 0.023, 0.089],
        "max_tau_d4": 615.0,
        "source": "Simulation 2, section 4 (Figs. 10, 11)",
    },
}
PAPER["S1-stable"] = PAPER["S1"]  # the paper has only one DAFC run; compare both with it
PAPER_ALPHA = [200.0, 600.0, 500.0, 400.0]


@dataclass
class Scenario:
    name: str
    controller: str  # "dafc" | "mfpic"
    title: str
    description: str


SCENARIOS: dict[str, Scenario] = {
    "S1": Scenario(
        "S1", "dafc", "S1 — DAFC, paper as written",
        "Plant, trajectory and DAFC defaults (kp = kd = 1, k1 = 0.4, alpha = 200, 600, 500, 400, "
        "sigma = 0.3, v_max = 42 V, Q = I), h = 1 ms, sample-hold order.",
    ),
    "S1-stable": Scenario(
        "S1-stable", "dafc", "S1-stable — DAFC with the stability analysis's design alpha",
        "As S1, with the adaptation gains alpha chosen by the project's linear stability analysis "
        "(docs/MODEL.md §6); every other parameter at its default.",
    ),
    "S2": Scenario(
        "S2", "mfpic", "S2 — MFPIC (docs/MODEL.md §4 interpretation)",
        "The MFPIC with its defaults (Table 4 gains ki, kp; s_e = s_r = 1, G0 = 1, beta = 0.5, "
        "k_tau = 1), plant tau_s and dtheta_m wired to the controller, same plant and trajectory.",
    ),
}
DEFAULT_SCENARIOS = ("S1", "S1-stable", "S2")


# The strictly stable design: at the paper's h = 1 ms the analysis may find no strictly stable
# alpha (a resonance above Nyquist) and fall back to its resolved-band criterion; at a step below
# that mode's limit it can design a strictly stable loop. This diagnostic reruns the analysis at
# STRICT_STEP and runs the closed loop at that step with its design, if (and only if) strict.
STRICT_STEP = 2e-4
STRICT_JSON = f"stability-h{STRICT_STEP * 1e3:g}ms.json"
STRICT_NAME = f"S1-stable at h = {STRICT_STEP * 1e3:g} ms (strictly stable design)"
