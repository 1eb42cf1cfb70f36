"""The acceptance criteria of the discrepancy workflow, scored on the evaluation matrix
(:func:`rigenergy.study.discrepancy.evaluation.score`) of every rig apart, drawn by its figure and
tabled by the report. The targets are those of the independent-data criteria (docs/discrepancy.md,
"Evaluation on independent data"), the same for the project's rig and the variant rig."""

#: (key in the evaluation's ``targets``, label, case kinds counted, target in % of cases)
CRITERIA = (
    ("single_named_right_pct", "single effect: right name first", ("single",), 95),
    ("magnitude_within_20pct_pct", "fitted magnitude within 20 %", ("single",), 100),
    ("gap_shrink_at_least_50_pct", "RMS gap shrinks >= 50 % where named", ("single", "pair"), 100),
    ("effect_free_clean_pct", "effect-free logs: nothing named", ("effect_free",), 95),
    ("pair_both_named_pct", "pair: both effects named", ("pair",), 80),
    ("left_out_no_confident_wrong_pct", "left-out effect: no confident wrong name", ("left_out",), 80),
    ("left_out_unexplained_pct", "outside the vocabulary: unexplained_residual", ("left_out",), 80),
)

#: PyBaMM's criterion (its cells have no vocabulary truth): (key in ``rigs.pybamm.targets``, label, target %)
PYBAMM_CRITERION = ("no_wrong_confident_name_pct", "PyBaMM cells: no wrong confident name", 100)
