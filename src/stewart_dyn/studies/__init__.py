"""Studies on top of the toolkit: the evaluation protocol (the paper's simulation and
"experiment", Tables 1-2, Figs. 6-10), its metrics and notes, the Monte-Carlo robustness
study, ``reproduce`` and its HTML report.

May import: every lower layer (core, hydraulics, model, sim, viz, control, identification,
scenario, tuning).
"""
