"""The "Differences from the paper" section: each explanation generated from the numbers of the
runs, of the diagnostic runs and of the stability analysis; nothing here is a stored result."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from .fmt import jsonable, num
from .modelvars import start_value, torque_unit
from .paper import PAPER, PAPER_ALPHA, STRICT_NAME
from .runs import Diagnostic, Run
from .sections import in_windows
from .stability import StabilityInfo

_Add = Callable[..., None]


@dataclass
class _Context:
    runs: Mapping[str, Run]
    st: StabilityInfo | None
    units: Sequence[str]
    hold: dict | None
    plant_vars: Mapping[str, Any]
    stop_time: float
    diags: Sequence[Diagnostic]

    @property
    def n(self) -> int:
        return len(self.units)


def differences(runs: Mapping[str, Run], st: StabilityInfo | None, units: Sequence[str], hold: dict | None,
                plant_vars: Mapping[str, Any], stop_time: float,
                diags: Sequence[Diagnostic] = ()) -> list[dict[str, Any]]:
    """[{topic, text, evidence, reproduced}] in the report's order."""
    out: list[dict[str, Any]] = []

    def add(topic: str, text: str, evidence: dict[str, Any], reproduced: bool | None = None) -> None:
        out.append({"topic": topic, "text": text, "evidence": jsonable(evidence), "reproduced": reproduced})

    c = _Context(runs, st, units, hold, plant_vars, stop_time, diags)
    for topic in (_s1_as_written, _s1_stable, _currents, _yhat, _start, _s2, _sampling):
        topic(c, add)
    return out


def _s1_as_written(c: _Context, add: _Add) -> None:
    """S1 as written."""
    runs, st, units, plant_vars, n = c.runs, c.st, c.units, c.plant_vars, c.n
    pe = PAPER["S1"]["max_e"]
    s1 = runs.get("S1")
    if s1 is not None and s1.status == "ok":
        ms = s1.metrics
        sat_joints = [m for m in ms if m["t_sat"] > 0]
        worse = [m for m in ms if m["joint"] <= len(pe) and m["max_abs_e"] > 1.5 * abs(pe[m["joint"] - 1])]
        parts = []
        ev: dict[str, Any] = {"max_abs_e": [m["max_abs_e"] for m in ms], "paper_max_e": pe[:n],
                              "t_sat": [m["t_sat"] for m in ms], "first_sat": [m["first_sat"] for m in ms],
                              "max_abs_e_thirds": [m["max_abs_e_thirds"] for m in ms]}
        _s1_stability_parts(st, s1, n, plant_vars, parts, ev)
        if sat_joints:
            first = min(m["first_sat"] for m in sat_joints)
            parts.append(
                "The voltage saturates (|v| ≥ v_max) on joint(s) " + ", ".join(str(m["joint"]) for m in sat_joints) +
                f"; the first saturation is at t = {first:.3f} s, and the time in saturation is " +
                ", ".join(f"{m['t_sat']:.3g} s (joint {m['joint']})" for m in sat_joints) +
                ". The paper says the control efforts stay below the maximum voltage without chattering (Fig. 6).")
        else:
            parts.append("The voltage never reaches v_max, as in the paper's Fig. 6.")
        cmp_ = "; ".join(
            f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {pe[m['joint'] - 1]:g}, "
            f"{m['max_abs_e'] / abs(pe[m['joint'] - 1]):.3g}×)" for m in ms if m["joint"] <= len(pe))
        parts.append("Largest tracking errors: " + cmp_ + ".")
        grow = [m for m in ms if m["max_abs_e_thirds"][0] and m["max_abs_e_thirds"][2] is not None
                and m["max_abs_e_thirds"][2] > 2 * m["max_abs_e_thirds"][0]]
        if grow:
            parts.append("The error envelope grows over the run on joint(s) " + ", ".join(
                f"{m['joint']} (max |e| per third of the run: " + ", ".join(num(x) for x in m["max_abs_e_thirds"]) + ")"
                for m in grow) + ".")
        reproduced = not worse and not sat_joints
        if not reproduced:
            parts.append("The paper's Simulation 1 therefore cannot be reproduced with the model and gains as written"
                         + (" (the errors exceed the paper's by more than 50 % on joint(s) "
                            + ", ".join(str(m["joint"]) for m in worse) + ")" if worse else "") + ".")
        add("S1 as written (paper gains)", " ".join(parts), ev, reproduced)


def _s1_stable(c: _Context, add: _Add) -> None:
    """S1 with the stable design."""
    runs, st, units, diags = c.runs, c.st, c.units, c.diags
    pe = PAPER["S1"]["max_e"]
    s1 = runs.get("S1")
    s1s = runs.get("S1-stable")
    if s1s is not None:
        if s1s.status == "ok":
            ms = s1s.metrics
            parts = [f"With the analysis's design alpha = {', '.join(num(a) for a in (st.design_alpha or []))}"
                     + (f" (spectral radius {st.design_spectral_radius:.6f})" if st and st.design_spectral_radius is not None else "")
                     + ", the largest errors are " + "; ".join(
                         f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {pe[m['joint'] - 1]:g}, "
                         f"{m['max_abs_e'] / abs(pe[m['joint'] - 1]):.3g}×)" for m in ms if m["joint"] <= len(pe)) + "."]
            if st is not None and st.design_criterion:
                parts.append(f"The analysis chose it by the criterion \"{st.design_criterion}\"" + (
                    " and the loop is strictly stable." if st.design_strictly_stable else
                    (", so it is not strictly stable: " + "; ".join(
                        f"the joint-{rr.get('joint')} resonance at {num(rr.get('natural_frequency'), 5)} rad/s has |λ| = "
                        f"{num(rr.get('modulus'), 10)} (×{num(rr.get('amplification_over_horizon'), 4)} over {num(st.horizon)} s)"
                        for rr in st.design_resonances) + (f"; all other modes decay (|λ| ≤ {num(st.design_resolved_spectral_radius, 8)})"
                                                         if st.design_resolved_spectral_radius is not None else "") + ".")))
            sat = [m for m in ms if m["t_sat"] > 0]
            parts.append(("The voltage saturates on joint(s) " + ", ".join(f"{m['joint']} ({m['t_sat']:.3g} s)" for m in sat) + ".")
                         if sat else "The voltage stays below v_max throughout.")
            if st is not None and st.design_alpha:
                ratio = [a / b for a, b in zip(st.design_alpha, PAPER_ALPHA)]
                parts.append("The design lowers α to " + ", ".join(f"{100 * x:.3g} %" for x in ratio)
                             + " of the paper's values, so the loop is slower than the paper's would be; the joints' largest "
                             "errors occur at t = " + ", ".join(f"{num(m['t_max_e'])} s" for m in ms) + ".")
            if s1 is not None and s1.status == "ok":
                parts.append("Compared with S1: max |e| " + ", ".join(
                    f"joint {a['joint']} {num(a['max_abs_e'])} → {num(b['max_abs_e'])}" for a, b in zip(s1.metrics, ms)) + ".")
            ev_s: dict[str, Any] = {"design_alpha": st.design_alpha if st else None, "max_abs_e": [m["max_abs_e"] for m in ms],
                                    "t_sat": [m["t_sat"] for m in ms]}
            dstrict = next((d for d in diags if d.name == STRICT_NAME), None)
            if dstrict is not None:
                parts.append(_strict_design_sentence(dstrict, s1s, st, units))
                ev_s["strict_design"] = {"status": dstrict.status, "reason": dstrict.reason, "step": dstrict.step,
                                         "stability": dstrict.extra.get("stability"),
                                         "max_abs_e": [m["max_abs_e"] for m in dstrict.metrics],
                                         "max_i_signed": [m["max_i_signed"] for m in dstrict.metrics],
                                         "t_sat": [m["t_sat"] for m in dstrict.metrics], "wall_time": dstrict.wall_time}
            add("S1 with a stable design", " ".join(parts), ev_s)
        else:
            add("S1 with a stable design", f"Not run: {s1s.reason}", {})


def _currents(c: _Context, add: _Add) -> None:
    """Currents."""
    runs, units, hold, n = c.runs, c.units, c.hold, c.n
    pi = PAPER["S1"]["max_i"]
    cur = [(nm, runs[nm]) for nm in ("S1", "S1-stable") if nm in runs and runs[nm].status == "ok"]
    if cur and cur[0][1].metrics and cur[0][1].metrics[0].get("max_i_signed") is not None:
        parts = []
        ev = {}
        for nm, r in cur:
            parts.append(f"{nm}: peak currents " + ", ".join(
                f"{num(m['max_i_signed'])} A" for m in r.metrics) + " (paper " + ", ".join(f"{x:g} A" for x in pi[:n]) + ").")
            ev[nm] = [m["max_i_signed"] for m in r.metrics]
        if hold and "i_a" in hold:
            parts.append("The plant's own static equilibrium at q = 0 needs holding currents " + ", ".join(
                f"{num(x)} A" for x in hold["i_a"]) + " (Ia = r g(q0)/Km; spring torques " +
                ", ".join(f"{num(x)} {torque_unit(units[j])}" for j, x in enumerate(hold.get('tau_s', []))) +
                "): motor 3 carries the gravity load of links 3–4, which is why its current is the largest and negative "
                "(docs/MODEL.md §1 sign convention).")
            ev["holding_current"] = hold["i_a"]
            if n >= 3 and abs(hold["i_a"][2]) > 0:
                parts.append(f"The paper's −3.7 A for motor 3 is {3.7 / abs(hold['i_a'][2]):.3g}× the static holding current.")
        for nm, r in cur:
            parts.append(f"{nm}: the peaks occur at t = " + ", ".join(f"{num(m['t_max_i'])} s" for m in r.metrics)
                         + "; RMS currents " + ", ".join(f"{num(m['rms_i'])} A" for m in r.metrics) + ".")
        add("Motor currents (Fig. 7)", " ".join(parts), ev)


def _yhat(c: _Context, add: _Add) -> None:
    """Fig. 8: yhat."""
    runs = c.runs
    for nm in ("S1", "S1-stable"):
        r = runs.get(nm)
        if r is None or r.status != "ok" or "yhat" not in r.extra or r.extra["yhat"] is None:
            continue
        yj = r.extra["yhat"]["joints"]
        parts = [f"{nm}: the paper says all nine ŷ_l of each controller are equal (indistinguishable in Fig. 8). "
                 "With the DAFC as specified, ŷ_l' = α (Xᵀ P2) ψ_l: each centre moves in proportion to its own firing "
                 "strength ψ_l, and near zero error only the Z–Z rule (l = 5) fires."]
        vmx = {m["joint"]: m["v_max"] for m in r.metrics}
        kinds = {}
        for d in yj:
            if d["max_abs_other_over_run"] <= 0.1 * d["max_abs_yhat5"]:
                kind = "ŷ5 dominates"
            elif d["max_abs_other_over_run"] > d["max_abs_yhat5"]:
                kind = "the other centres outgrow ŷ5"
            else:
                kind = "ŷ5 and the others are of similar size but not equal"
            kinds[d["joint"]] = kind
            wind = d["max_abs_other_over_run"] > vmx.get(d["joint"], math.inf) or d["max_abs_yhat5"] > vmx.get(d["joint"], math.inf)
            parts.append(
                f"Joint {d['joint']}: {kind} — max |ŷ5| over the run {num(d['max_abs_yhat5'])} V, max |ŷ_l| of the other eight "
                f"{num(d['max_abs_other_over_run'])} V, largest |ŷ_l − ŷ5| {num(d['max_spread_over_run'])} V; ψ5 mean "
                f"{d['psi5_mean']:.3f}, min {d['psi5_min']:.3f}, ψ5 > 0.9 for {100 * d['psi5_frac_above_0_9']:.1f} % of the time"
                + (f"; centres beyond v_max = {num(vmx.get(d['joint']))} V: the adaptation winds up while the output is "
                   "clipped (law (31) has no projection or saturation feedback)" if wind else "") + ".")
        equal = all(d["max_spread_over_run"] <= 1e-6 * max(1.0, abs(d["max_abs_yhat5"])) for d in yj)
        parts.append("The nine centres are equal here, as the paper says." if equal else
                     "The centres are not equal: ŷ_l(t) = ŷ_l(0) + ∫ α XᵀP2 ψ_l dt differ whenever the firing strengths ψ_l "
                     "differ, and with the membership functions (18) ψ5 → 1, ψ_l → 0 (l ≠ 5) near zero error while large "
                     "errors fire the outer rules. Fig. 8's remark cannot be reproduced with (20), (21), (31) as written.")
        r.extra["yhat"]["classification"] = kinds
        add(f"Adapting parameters ŷ (Fig. 8), {nm}", " ".join(parts), r.extra["yhat"], equal)


def _start(c: _Context, add: _Add) -> None:
    """T = 0: joint 3 falls under gravity."""
    runs, units, diags, n = c.runs, c.units, c.diags, c.n
    base = next((runs[nm] for nm in ("S1", "S1-stable", "S2") if nm in runs and runs[nm].status == "ok"), None)
    if base is not None and "start" in base.extra:
        se = base.extra["start"]
        parts = []
        if se.get("ddq0") is not None:
            parts.append("All scenarios start from the default state of docs/MODEL.md §1 (q = 0, θm = 0, Ia = 0, at rest) with "
                         "ŷ(0) = 0, so v(0) = 0 and no spring torque holds the links: the plant's accelerations at "
                         "t = 0 are ddq(0) = " + ", ".join(f"{num(x)} {units[j]}/s²" for j, x in enumerate(se["ddq0"])) + ".")
        if n >= 3:
            for nm in ("S1", "S1-stable", "S2"):
                r = runs.get(nm)
                if r is None or r.status != "ok":
                    continue
                s = r.extra["start"]
                parts.append(f"{nm}: in the first {s['window']:g} s joint 3's error peaks at {num(s['e_signed_peak_window'][2])} "
                             f"{units[2]} (t = {s['t_peak_window'][2]:.3f} s).")
        dmap = {d.base: d for d in diags if d.name.endswith("from equilibrium") and d.status == "ok"}
        cmp_ev = {}
        for nm in ("S1", "S1-stable", "S2"):
            r, d = runs.get(nm), dmap.get(nm)
            if r is None or r.status != "ok" or d is None:
                continue
            cmp_ev[nm] = {"default": [m["max_abs_e"] for m in r.metrics], "equilibrium": [m["max_abs_e"] for m in d.metrics],
                          "default_i": [m["max_i_signed"] for m in r.metrics], "equilibrium_i": [m["max_i_signed"] for m in d.metrics]}
            parts.append(f"{nm} started from the static equilibrium instead (diagnostic run): max |e| " + ", ".join(
                f"joint {a['joint']} {num(a['max_abs_e'])} → {num(b_['max_abs_e'])} {units[a['joint'] - 1]}"
                for a, b_ in zip(r.metrics, d.metrics)) + "; peak currents " + ", ".join(
                f"{num(a['max_i_signed'])} → {num(b_['max_i_signed'])} A" for a, b_ in zip(r.metrics, d.metrics)) + ".")
        se = dict(se, equilibrium_comparison=cmp_ev)
        if cmp_ev:
            parts.append("So the part of each error that disappears with the equilibrium start is due to the initial fall "
                         "under gravity, not to the controller's tracking; the paper does not say how its simulation started.")
        else:
            parts.append("The paper does not say how its simulation started (an equilibrium start, the docs/MODEL.md §1 option, "
                         "would avoid the fall).")
        add("Start at t = 0 (joint 3 under gravity)", " ".join(parts), se)


def _s2(c: _Context, add: _Add) -> None:
    """S2."""
    runs, units, hold, stop_time, diags, n = c.runs, c.units, c.hold, c.stop_time, c.diags, c.n
    s2 = runs.get("S2")
    if s2 is not None and s2.status == "ok":
        ms = s2.metrics
        p2 = PAPER["S2"]["max_e"]
        parts = ["Largest MFPIC tracking errors: " + "; ".join(
            f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {p2[m['joint'] - 1]:g}, "
            f"{m['max_abs_e'] / p2[m['joint'] - 1]:.3g}×)" for m in ms if m["joint"] <= len(p2)) + "."]
        grow = [m for m in ms if m["max_abs_e_thirds"][0] and m["max_abs_e_thirds"][2] is not None
                and m["max_abs_e_thirds"][2] > 1.2 * m["max_abs_e_thirds"][0]]
        if grow:
            parts.append("The error grows over the run on joint(s) " + ", ".join(str(m["joint"]) for m in grow)
                         + " (the paper: oscillations of joints 1 and 2 increase).")
        ev: dict[str, Any] = {"max_abs_e": [m["max_abs_e"] for m in ms], "paper": p2[:n]}
        mf = s2.extra.get("mfpic") or {}
        if mf.get("joints"):
            rows = mf["joints"]
            parts.append(
                "Under this project's interpretation (docs/MODEL.md §4) the torque command is an incremental PI with "
                "|F_E|, |F_R| ≤ 1 and G_k ≤ G0, so it can change at most |dτ_d/dt| ≤ G0 (kp s_r + ki s_e) per second: "
                + ", ".join(f"joint {d['joint']}: bound {num(d['rate_bound'])}, observed max {num(d['max_rate_observed'])} "
                            f"{torque_unit(units[d['joint'] - 1])}/s" for d in rows) + ".")
            parts.append(f"Over {mf.get('duration', stop_time):g} s τ_d can therefore reach at most " + ", ".join(
                f"{num(d['max_reachable_tau_d'])} {torque_unit(units[d['joint'] - 1])}" for d in rows)
                + "; the run's largest |τ_d| is " + ", ".join(f"{num(d['max_abs_tau_d'])}" for d in rows) + ".")
            if n >= 4 and rows[3]["max_reachable_tau_d"] is not None:
                parts.append(f"The paper's 615 N·m for joint 4 (Fig. 11) is {615.0 / max(rows[3]['max_reachable_tau_d'], 1e-300):.3g}× what "
                             "this interpretation can produce: the paper's MFPIC must differ (other output scaling or "
                             "gain units); its source (Tang et al. 2001) is not available here.")
            if hold and "tau_s" in hold and n >= 3 and rows[2]["rate_bound"]:
                need = abs(hold["tau_s"][2])
                tneed = need / rows[2]["rate_bound"]
                parts.append(f"Joint 3 needs {num(need)} N of spring force just to hold links 3–4 against gravity; at "
                             f"{num(rows[2]['rate_bound'])} N/s the command needs at least {num(tneed)} s to get there "
                             f"({'longer than' if tneed > stop_time else 'within'} the {stop_time:g} s run), so joint 3 sags and its error is "
                             "set by that ramp rather than by the fuzzy rules.")
                ev["joint3_holding_force"] = need
                ev["joint3_time_to_hold"] = tneed
            ev["mfpic"] = mf
        qf = s2.result.vector("plant", "q")[-1]
        dqf = s2.result.vector("plant", "dq")[-1]
        far = [j for j in range(n) if s2.metrics[j]["max_abs_e"] > 10 * p2[j]] if n <= len(p2) else []
        if far:
            parts.append("At t = " + f"{s2.result.time[-1]:g} s the joints stand at q = " + ", ".join(
                f"{num(qf[j])} {units[j]}" for j in range(n)) + " moving at dq = " + ", ".join(
                f"{num(dqf[j])} {units[j]}/s" for j in range(n)) + "; the plant model has no end stops (docs/MODEL.md §1 specifies "
                "none), so errors of joint(s) " + ", ".join(str(j + 1) for j in far) + " are those of the unconstrained model.")
        d2 = next((d for d in diags if d.base == "S2" and d.name.endswith("from equilibrium") and d.status == "ok"), None)
        if d2 is not None:
            parts.append("Started from the static equilibrium with τ_d(0) = the holding torque (diagnostic run), the MFPIC's "
                         "max |e| is " + ", ".join(f"{num(m['max_abs_e'])} {units[m['joint'] - 1]}" for m in d2.metrics)
                         + " (paper " + ", ".join(f"{x:g}" for x in p2[:n]) + ").")
            ev["equilibrium_start"] = [m["max_abs_e"] for m in d2.metrics]
        sat = [m for m in ms if m["t_sat"] > 0]
        if sat:
            parts.append("The MFPIC's voltage saturates on joint(s) " + ", ".join(f"{m['joint']} ({m['t_sat']:.3g} s)" for m in sat) + ".")
        add("S2: MFPIC", " ".join(parts), ev)


def _sampling(c: _Context, add: _Add) -> None:
    """Master / sampling."""
    runs, units, diags = c.runs, c.units, c.diags
    text = ("All runs use the exact sample-and-hold loop (docs/MODEL.md §2): at each t_k the master sets the controller's inputs, "
            "reads its v (direct feedthrough) and passes it to the plant before stepping, so there is no added delay; the "
            "plant integrates internally with v held. The paper gives T = 1 ms but not its solver or coupling.")
    ev2: dict[str, Any] = {"order": "sample-hold"}
    dl = next((d for d in diags if d.name.endswith("delayed exchange") and d.status == "ok"), None)
    if dl is not None and dl.base in runs and runs[dl.base].status == "ok":
        base_m = runs[dl.base].metrics
        text += (f" With the one-step-delay exchange of libcosim/ecos instead (diagnostic run), {dl.base}'s max |e| becomes "
                 + ", ".join(f"{num(b_['max_abs_e'])} (was {num(a['max_abs_e'])}) {units[a['joint'] - 1]}" for a, b_ in zip(base_m, dl.metrics))
                 + " and the time in saturation " + ", ".join(f"{num(b_['t_sat'])} s" for b_ in dl.metrics) + ".")
        ev2["delayed"] = {"max_abs_e": [m["max_abs_e"] for m in dl.metrics], "t_sat": [m["t_sat"] for m in dl.metrics]}
    add("Sampling and coupling", text, ev2)


def _s1_stability_parts(st: StabilityInfo | None, s1: Run, n: int, plant_vars: Mapping[str, Any],
                        parts: list[str], ev: dict[str, Any]) -> None:
    """What the stability analysis says about the paper's gains (S1 as written)."""
    if st is not None and st.paper_spectral_radius is not None:
        rho = st.paper_spectral_radius
        ev["paper_spectral_radius"] = rho
        if rho >= 1.0:
            growth = math.log(rho) / s1.result.step
            ev["growth_rate_per_s"] = growth
            parts.append(
                f"The project's linearised sampled loop with the paper's gains has spectral radius ρ = {rho:.6f} ≥ 1: "
                f"the equilibrium the controller should hold is unstable (the dominant mode grows like exp({growth:.3g} t), "
                f"doubling every {math.log(2) / growth:.3g} s while the voltage is unsaturated).")
        else:
            parts.append(f"The linearised sampled loop with the paper's gains has spectral radius ρ = {rho:.6f} < 1 (stable about the start).")
    if st is not None and st.paper_modes:
        unstable = [m for m in st.paper_modes if (m.get("modulus") or 0) >= 1.0]
        if unstable:
            ev["unstable_modes"] = unstable
            parts.append("Its unstable modes (|λ| ≥ 1) are: " + "; ".join(
                f"joint {m['joint']} ({m['state']}), |λ| = {m['modulus']:.7f}, "
                f"s = {m['s'].real:+.4g} {'+' if m['s'].imag >= 0 else '−'} {abs(m['s'].imag):.4g}i 1/s "
                f"(ωn {m['wn']:.4g} rad/s, growth time constant {1 / m['s'].real:.3g} s)"
                for m in unstable if m["s"].real > 0) + ".")
        h_ = st.step or s1.result.step
        nyq = math.pi / h_
        above = [m for m in st.open_loop_modes if (m.get("wd") or 0) > nyq]
        if above:
            parts.append("The open-loop plant has oscillatory mode(s) above the Nyquist frequency π/h = "
                         f"{nyq:.5g} rad/s of the {h_ * 1e3:g} ms sampling: " + ", ".join(
                             f"{m['wd']:.5g} rad/s (joint {m['joint']}, ζ = {num(m['zeta'], 3)})" for m in above)
                         + "; the sampled controller sees them aliased.")
            ev["modes_above_nyquist"] = above
    if st is not None and st.linearised:
        parts.append("About zero error the DAFC is the linear controller v = kP e + kI ∫e + kII ∫∫e with kP = αP22 = " + ", ".join(
            f"{num(d.get('proportional'))}" for d in st.linearised) + " V per rad (or m) on joints 1–" + str(len(st.linearised))
            + "; a motor voltage of kP·e drives the motor near the speed kP·e/Kb, i.e. the link near r·kP·e/Kb, a "
            "position-loop bandwidth of r·kP/Kb = " + ", ".join(
                num(_bandwidth(d, plant_vars)) for d in st.linearised)
            + " rad/s against the flexible modes listed in the stability section.")
        ev["linearised"] = st.linearised
    if st is not None and (st.alpha_stable_at_nominal or st.alpha_windows):
        flags = st.alpha_stable_at_nominal or [bool(in_windows(PAPER_ALPHA[j], st.alpha_windows[j]))
                                               for j in range(min(n, len(st.alpha_windows or [])))]
        outside = [j + 1 for j, ok in enumerate(flags) if not ok]
        if outside:
            parts.append("With the other joints at the paper's gains, no joint's own alpha makes the loop stable"
                         if all(not w for w in (st.alpha_windows or [])) and st.alpha_windows else
                         "The paper's alpha lies outside the stable window of joint(s) " + ", ".join(map(str, outside)))
            parts[-1] += "."
        ev["paper_alpha_outside_window"] = outside
    if st is not None and st.uniform_scale_window is not None and not st.uniform_scale_window:
        parts.append("No common scale s of the paper's alpha (equivalently, no scale of Q) in "
                     + (f"{num(st.uniform_scan[0])}…{num(st.uniform_scan[1])}" if st.uniform_scan else "the scan")
                     + " is stable either.")


def _strict_design_sentence(d: Diagnostic, base: Run, st: StabilityInfo | None, units: Sequence[str]) -> str:
    """One sentence: the strictly stable design at d.step against S1-stable at the report's h."""
    hd = f"{(d.step or 0.0) * 1e3:g} ms"
    hb = f"{base.result.step * 1e3:g} ms" if base.result is not None else "the report's h"
    if d.status != "ok":
        return f"The diagnostic run with a strictly stable design at h = {hd} was not run ({d.status}): {d.reason}."
    sx = d.extra.get("stability") or {}
    alpha = sx.get("alpha") or []

    def ratio(a: float | None, b: float | None) -> str:
        return f"×{a / b:.3g}" if a is not None and b else "×—"

    text = (f"At h = {hd} the analysis rerun with --step {d.step:g} (`{sx.get('json')}`) finds a strictly stable design, "
            f"alpha = " + ", ".join(num(a) for a in alpha))
    if st is not None and st.design_alpha and len(st.design_alpha) == len(alpha):
        text += " (" + ", ".join(ratio(a, b) for a, b in zip(alpha, st.design_alpha)) + f" the {hb} design's)"
    text += f", spectral radius {num(sx.get('spectral_radius'), 10)} < 1"
    if st is not None and st.design_spectral_radius is not None:
        text += (f" (at {hb}: {num(st.design_spectral_radius, 10)}, "
                 + ("strictly stable" if st.design_strictly_stable else "not strictly stable") + ")")
    ms, mb = d.metrics, base.metrics
    t_end = (d.extra.get("simulated") or [0.0, 0.0])[1]
    text += (f"; run with it at h = {hd} for {t_end:g} s ({d.extra.get('n_steps')} steps, diagnostic run, wall time "
             f"{d.wall_time:.2g} s) the loop has max |e| " + ", ".join(
                 f"{num(a['max_abs_e'])} {units[a['joint'] - 1]}" for a in ms) + f" on joints 1–{len(ms)} ("
             + ", ".join(ratio(a["max_abs_e"], b["max_abs_e"]) for a, b in zip(ms, mb)) + f" those of S1-stable at {hb}), "
             "peak i_a " + ", ".join(num(a["max_i_signed"]) for a in ms) + " A (at " + hb + ": "
             + ", ".join(num(b["max_i_signed"]) for b in mb) + " A) and time in saturation "
             + ", ".join(num(a["t_sat"]) for a in ms) + " s (at " + hb + ": " + ", ".join(num(b["t_sat"]) for b in mb) + " s)")
    pairs = [(a["joint"], a["max_abs_e"] / b["max_abs_e"]) for a, b in zip(ms, mb) if a["max_abs_e"] > 0 and b["max_abs_e"] > 0]
    if pairs:
        j, r = max(pairs, key=lambda jr: abs(math.log(jr[1])))
        text += f", the largest change of max |e| being on joint {j} (×{r:.3g})"
    return text + "."


def _bandwidth(lin: Mapping[str, Any], plant_vars: Mapping[str, Any]) -> float | None:
    """r kP / Kb: the position-loop crossover of the linearised DAFC with an ideal velocity-source motor."""
    j = lin.get("joint")
    r = start_value(plant_vars, f"r[{j}]")
    kb = start_value(plant_vars, f"Kb[{j}]")
    kp = lin.get("proportional")
    if r is None or kb is None or kp is None or kb == 0:
        return None
    return float(r * kp / kb)


