"""The validation report's generator, one module per section of docs/validation.md; docs/make_report.py runs them.

Each section module has ``run()``: it computes through the library (or the scenario runner), writes its tables
to docs/data and its figures to docs/figures, and records the numbers the text cites (:func:`common.note`).
Shared helpers: :mod:`.common` (folders, numbers, log, figures), :mod:`.sweeps` (the standard sweeps, jumps),
:mod:`.study_tables` (study summaries), :mod:`.scenarios` (FMU scenario runs).
"""
