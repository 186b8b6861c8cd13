"""``manylights bench``: speed against accuracy, side by side with the peers.

Modules
-------
:mod:`.cli`       the command (``HELP``, ``add_arguments``, ``run``).
:mod:`.sweep`     the sweep and its budget rules (:class:`~.sweep.BenchConfig`, ``QUICK``).
:mod:`.groups`    one group (scene × light set) and its run records.
:mod:`.runners`   manylights variants from the method registry, and the peers.
:mod:`.scenes`    the benchmark scenes and seeded light placements.
:mod:`.timing`    warm-up/repeat timing, flop counts per pixel-light, the FMA peak.
:mod:`.accuracy`  metrics against the float64 reference, pixel subsets, bootstrap CI.
:mod:`.vtk_peer`  pyvista/VTK forward rendering of the same scene and lights.
:mod:`.schema`    the documented ``results.json`` schema and its checker.
:mod:`.report`    JSON, CSV, the table and ``report.md`` (atomic writes).
:mod:`.charts`    the four PNG charts.
"""
