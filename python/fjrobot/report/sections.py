"""The sections of report.md: per scenario, the stability analysis, the comparison, the diagnostics."""

from __future__ import annotations

import json
from typing import Any, Mapping, Sequence

from .fmt import complex_str, jsonable, num, ratio_text, table
from .paper import PAPER, PAPER_ALPHA
from .robot_check import short_run_note
from .runs import Diagnostic, Run
from .stability import StabilityInfo


def scenario_section(run: Run, units: Sequence[str]) -> str:
    sc = run.scenario
    lines = [f"### {sc.title}", "", sc.description, ""]
    if run.params:
        lines += [f"Parameters set: `{json.dumps(jsonable(run.params))}`", ""]
    if run.status != "ok":
        lines += [f"**Not run ({run.status}):** {run.reason}", ""]
        return "\n".join(lines)
    res = run.result
    lines += [f"Simulated {res.time[0]:g}–{res.time[-1]:g} s, h = {res.step * 1e3:g} ms, "
              f"{res.info.get('n_steps')} steps, order {res.order}; wall time {run.wall_time:.2f} s. "
              f"Raw results: `{sc.name}.csv`.", ""]
    if run.extra.get("P"):
        P = run.extra["P"]
        lines += ["Lyapunov solution of (28) as the DAFC FMU computed it (calculated parameters): "
                  + ", ".join(f"{k} = {num(v, 6)}" for k, v in P.items()) + ".", ""]
    short = short_run_note(float(res.time[-1]))
    paper = PAPER.get(sc.name, {})
    if short and paper:
        lines += [f"**{short}**", ""]
    pe = paper.get("max_e")
    pi = paper.get("max_i")
    header = ["joint", "max abs(e)", "signed max e", "paper max e", "ratio", "t at max (s)", "RMS e",
              "max i_a (signed, A)", "paper max i_a (A)", "peak abs(v) (V)", "RMS v (V)", "RMS i_a (A)",
              "time in saturation (s)", "first saturation (s)"]
    rows = []
    for m in run.metrics:
        j = m["joint"] - 1
        u = units[j]
        rows.append([
            m["joint"], f"{num(m['max_abs_e'])} {u}", f"{num(m['max_e_signed'])} {u}",
            f"{num(pe[j])} {u}" if pe and j < len(pe) else "—",
            ratio_text(m["max_abs_e"], abs(pe[j])) if pe and j < len(pe) else "—",
            num(m["t_max_e"]), f"{num(m['rms_e'])} {u}",
            num(m["max_i_signed"]), num(pi[j]) if pi and j < len(pi) else "—",
            num(m["peak_abs_v"]), num(m["rms_v"]), num(m["rms_i"]),
            f"{num(m['t_sat'])} ({100 * m['frac_sat']:.1f} %)", num(m["first_sat"]),
        ])
    lines += [table(header, rows), ""]
    if paper:
        lines += [f"Paper's values from {paper['source']}; the paper reports one signed maximum per joint "
                  "and does not say whether it is the largest absolute value.", ""]
    pngs = [f for f in run.files if f.endswith(".png")]
    if pngs:
        lines += ["Figures:", ""]
        for f in pngs:
            lines += [f"![{f}]({f})", ""]
    return "\n".join(lines)


def in_windows(x: float, windows: Sequence[tuple[float | None, float | None]] | None) -> bool | None:
    if windows is None:
        return None
    return any((lo is None or lo < x) and (hi is None or x < hi) for lo, hi in windows)


def windows_text(windows: Sequence[tuple[float | None, float | None]] | None,
                 scan: tuple[float, float] | None) -> str:
    if windows is None:
        return "—"
    if not windows:
        return "none (no stable value in the scan" + (f" {num(scan[0])}…{num(scan[1])}" if scan else "") + ")"
    parts = []
    for lo, hi in windows:
        l = num(lo) if lo is not None else (f"≤{num(scan[0])}" if scan else "0")
        r = num(hi) if hi is not None else (f"≥{num(scan[1])}" if scan else "∞")
        parts.append(f"({l}, {r})")
    return " ∪ ".join(parts)


def _modes_table(modes: Sequence[Mapping[str, Any]], k: int, discrete: bool) -> str:
    rows = []
    for i, m in enumerate(modes[:k]):
        z = m.get("z")
        row = [i + 1]
        if discrete:
            row += [complex_str(z) if z is not None else "—", num(m.get("modulus"), 10),
                    "**unstable**" if (m.get("modulus") or 0) >= 1 else "stable"]
        s_ = m.get("s")
        row += [complex_str(s_) if s_ is not None else "—", num(m.get("wn"), 6), num(m.get("zeta"), 4),
                f"{m.get('joint')} ({100 * m['share']:.0f} %)" if m.get("share") is not None else str(m.get("joint")),
                f"`{m.get('state')}`"]
        rows.append(row)
    head = ["#"] + (["λ (discrete)", "abs(λ)", ""] if discrete else []) + \
        ["s = ln(λ)/h (1/s)" if discrete else "s (1/s)", "ωn (rad/s)", "ζ", "joint (share)", "dominant state"]
    return table(head, rows)


def stability_section(st: StabilityInfo | None, n: int) -> str:
    lines = ["## Stability analysis (docs/MODEL.md §6)", ""]
    if st is None:
        return "\n".join(lines + ["Not run.", ""])
    lines += [f"Command: `{' '.join(st.command)}` (wall time {st.wall_time:.1f} s). Its JSON is kept as "
              f"`stability.json`" + (f" (schema `{st.schema}`)." if st.schema else "."), ""]
    if not st.ran:
        return "\n".join(lines + [f"**The stability analysis failed:** {st.message}", "",
                                  "S1-stable cannot run without its design alpha.", ""])
    if not st.ok:
        lines += [f"**No stable design:** {st.message}. S1-stable is skipped.", ""]
    if st.extra.get("model"):
        lines += [f"Model: {st.extra['model']}; robot: {st.extra.get('robot', '—')}; h = {num(st.step)} s.", ""]
    if st.linearised:
        lines += ["Linearised DAFC about zero error (only the Z–Z rule fires): v = kP e + kI ∫e + kII ∫∫e, per joint "
                  "with the paper's alpha:", ""]
        lines += [table(["joint", "kP (V per rad or m)", "kI", "kII"],
                         [[d.get("joint"), num(d.get("proportional")), num(d.get("integral")), num(d.get("double_integral"))]
                          for d in st.linearised]), ""]
    pa = st.paper_alpha or PAPER_ALPHA[:n]
    rows = []
    for j in range(n):
        w = st.alpha_windows[j] if st.alpha_windows and j < len(st.alpha_windows) else None
        inside = st.alpha_stable_at_nominal[j] if st.alpha_stable_at_nominal else in_windows(pa[j], w)
        dw = st.design_windows[j] if st.design_windows and j < len(st.design_windows) else None
        rows.append([j + 1, num(pa[j]) if j < len(pa) else "—", windows_text(w, st.alpha_scan),
                     num(inside) if inside is not None else "—",
                     num(st.design_alpha[j]) if st.design_alpha and j < len(st.design_alpha) else "—",
                     windows_text(dw, st.alpha_scan) if dw is not None else "—"])
    lines += [table(["joint", "paper alpha", "stable alpha_j window (others at paper alpha)", "paper alpha stable",
                      "design alpha", "window (others at design)"], rows), ""]
    qrows = _stability_quantities(st)
    lines += [table(["quantity", "value"], qrows), ""]
    if st.step_sensitivity:
        lines += ["Sensitivity to the communication step (uniform-scale window of the paper's alpha):", "",
                  table(["h (ms)", "unresolved resonances", "stable scale window"],
                         [[num(sp["step"] * 1e3), sp.get("unresolved_resonances"), windows_text(sp["intervals"], st.uniform_scan)]
                          for sp in st.step_sensitivity]), ""]
    if st.paper_modes:
        lines += [f"Dominant modes of the linearised sampled loop with the paper's alpha (one of each conjugate pair, "
                  f"abs(λ) descending; {len(st.paper_modes)} listed by the analysis):", ""]
        lines += [_modes_table(st.paper_modes, 8, True), ""]
    elif st.paper_eigenvalues:
        ev = sorted(st.paper_eigenvalues, key=lambda z: -abs(z))[:12]
        lines += ["Largest eigenvalues with the paper's alpha: " + ", ".join(f"{complex_str(z)} (abs {num(abs(z), 8)})" for z in ev), ""]
    if st.design_modes:
        lines += ["Dominant modes with the design alpha:", "", _modes_table(st.design_modes, 6, True), ""]
    if st.open_loop_modes:
        osc = [m for m in st.open_loop_modes if m.get("wd") and m["wd"] > 1e-6]
        if osc:
            lines += ["Open-loop plant: oscillatory modes (continuous time) " + "; ".join(
                f"{num(m['wd'], 5)} rad/s, ζ = {num(m['zeta'], 3)} (joint {m['joint']}, `{m['state']}`)" for m in osc) + ".", ""]
    if st.notes:
        lines += ["Notes of the analysis:", ""] + [f"- {x}" for x in st.notes] + [""]
    return "\n".join(lines)


def comparison_section(runs: Mapping[str, Run], units: Sequence[str]) -> str:
    names = [nm for nm in ("S1", "S1-stable", "S2") if nm in runs and runs[nm].status == "ok"]
    lines = ["## DAFC (as written, stable design) vs MFPIC on the same plant and trajectory", ""]
    if len(names) < 2:
        return "\n".join(lines + ["Fewer than two scenarios ran; nothing to compare.", ""])
    keys = [("max_abs_e", "max abs(e)", True), ("rms_e", "RMS e", True), ("peak_abs_v", "peak abs(v) (V)", False),
            ("rms_v", "RMS v (V)", False), ("max_abs_i", "peak abs(i_a) (A)", False), ("rms_i", "RMS i_a (A)", False),
            ("t_sat", "time in saturation (s)", False)]
    n = len(units)
    header = ["joint", "quantity"] + names
    rows = []
    for j in range(n):
        for key, label, unit in keys:
            row = [j + 1, label + (f" ({units[j]})" if unit else "")]
            for nm in names:
                row.append(num(runs[nm].metrics[j].get(key)))
            rows.append(row)
    lines += [table(header, rows), ""]
    walls = [[nm, num(runs[nm].wall_time, 4)] for nm in names]
    lines += ["Wall times of the runs (s): " + ", ".join(f"{a} {b}" for a, b in walls), ""]
    return "\n".join(lines)


def diagnostics_section(diags: Sequence[Diagnostic], runs: Mapping[str, Run], units: Sequence[str]) -> str:
    lines = ["## Diagnostic runs", "",
             "Variations of the scenarios above, run to test the explanations below (same plant, trajectory and stop "
             "time, and the base scenario's h unless the change says otherwise; not part of the paper's set).", ""]
    if not diags:
        return "\n".join(lines + ["None run.", ""])
    rows = []
    for d in diags:
        base = runs[d.base]
        if d.status != "ok":
            rows.append([d.name, d.change, f"{d.status}: {d.reason}", "", "", "", ""])
            continue
        rows.append([
            d.name, d.change,
            ", ".join(f"{num(m['max_abs_e'])} {units[m['joint'] - 1]}" for m in d.metrics),
            ", ".join(f"{num(m['max_abs_e'])}" for m in base.metrics),
            ", ".join(f"{num(m['max_i_signed'])}" for m in d.metrics),
            ", ".join(f"{num(m['t_sat'])}" for m in d.metrics),
            num(d.wall_time, 4),
        ])
    lines += [table(["run", "change", "max abs(e) per joint", "same, base scenario", "max i_a per joint (A)",
                      "time in saturation per joint (s)", "wall time (s)"], rows), ""]
    return "\n".join(lines)


def _resonances_text(rs: Sequence[Mapping[str, Any]], horizon: float | None) -> str:
    if not rs:
        return "—"
    return "; ".join(
        f"joint {r.get('joint')} at {num(r.get('natural_frequency'), 5)} rad/s"
        + (f", abs(λ) = {num(r.get('modulus'), 10)}, ×{num(r.get('amplification_over_horizon'), 4)} over {num(horizon)} s"
           if r.get("modulus") is not None else "")
        + (f", ζ = {num(r.get('damping_ratio'), 3)}, ωn·h = {num(r.get('omega_h'), 4)}" if r.get("omega_h") is not None else "")
        for r in rs)


def _stability_quantities(st: StabilityInfo) -> list[list[str]]:
    qrows = [
        ["spectral radius ρ of the sampled loop, paper alpha", num(st.paper_spectral_radius, 10)],
        ["paper alpha stable (ρ < 1)", num(st.paper_stable)],
        ["spectral radius without the unresolved resonance(s), paper alpha", num(st.paper_resolved_spectral_radius, 10)],
        ["unresolved resonances of the plant (not resolved by the sampling)", _resonances_text(st.unresolved_resonances, st.horizon)],
        ["uniform scale s (alpha = s · paper alpha), " + (st.uniform_criterion or "strict"),
         windows_text(st.uniform_scale_window, st.uniform_scan)],
    ]
    if st.uniform_resolved_window is not None:
        qrows.append(["uniform scale s, " + (st.uniform_resolved_criterion or "resolved band"),
                      windows_text(st.uniform_resolved_window, st.uniform_scan)])
    qrows += [
        ["design alpha", ", ".join(num(a) for a in st.design_alpha) if st.design_alpha else "—"],
        ["design criterion", st.design_criterion or "—"],
        ["design strictly stable (ρ < 1)", num(st.design_strictly_stable)],
        ["spectral radius, design alpha", num(st.design_spectral_radius, 10)],
        ["spectral radius without the unresolved resonance(s), design alpha", num(st.design_resolved_spectral_radius, 10)],
        ["resonances with the design alpha", _resonances_text(st.design_resonances, st.horizon)],
        ["uniform scale window of the design alpha", windows_text(st.design_uniform_window, st.uniform_scan)
         if st.design_uniform_window is not None else "—"],
        ["design rule", st.design_rule or "—"],
        ["why no design", st.design_error or "—"],
    ]
    return qrows
