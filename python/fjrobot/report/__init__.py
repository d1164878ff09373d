"""The paper report (`fjrobot report`): runs the scenarios of docs/MODEL.md §5 on the FMUs and writes
what it finds.

Scenarios (all on fmpy, `cosim.simulate_loop`, sample-hold order: no added delay):
  S1         "paper as written": plant, trajectory and DAFC defaults (alpha = 200, 600, 500, 400)
  S1-stable  the same with the DAFC adaptation gains alpha of the stability analysis's stable
             design (the Rust bin `stability`, run from the repository root)
  S2         the MFPIC of docs/MODEL.md §4 with its defaults (Table 4), tau_s and dtheta_m wired from
             the plant

Writes into the output folder: report.md, summary.json, <scenario>.csv (time and every recorded
variable), PNG figures like the paper's Figs. 3-8 (S1, S1-stable) and 10-11 (S2), stability.json
(the analysis's own output) and, with the diagnostic runs, stability-h0.2ms.json (the analysis
rerun at h = 0.2 ms, whose design is used only if strictly stable). Exit status 0 only if every
requested scenario ran; a scenario that cannot run (FMU missing, simulation error, stability
analysis failed for S1-stable) is reported in report.md and summary.json and makes the exit
status non-zero. Every explanation in "Differences from the paper" is generated from the numbers
of the runs and of the analysis.

Modules: paper (the paper's numbers, the scenarios), stability (the analysis and its JSON),
runs (running scenarios and diagnostics), metrics, evidence, modelvars, figures, fmt, sections,
differences, app (the whole report). Importing this package loads nothing heavy; `fjrobot.cli`
relies on that for a fast --help.
"""
