"""``manylights bench``: speed against accuracy, side by side with the peers.

Modules
-------
:mod:`.cli`       the command (``HELP``, ``add_arguments``, ``run``).
:mod:`.sweep`     the sweep and its budget rules (:class:`~.sweep.BenchConfig`).
:mod:`.presets`   ``QUICK`` (``--quick``) and ``MANY`` (``--preset many``).
:mod:`.groups`    one group (scene × light set) and its run records.
:mod:`.runners`   manylights variants from the method registry, and the peers.
:mod:`.scenes`    the benchmark scenes and seeded light placements.
:mod:`.families`  the seeded scene families (materials, lights) on
                  :mod:`.family_geometry` (floor, primitives, camera per seed).
:mod:`.timing`    warm-up/repeat timing, flop counts per pixel-light, the FMA peak.
:mod:`.accuracy`  metrics against the float64 reference, pixel subsets, bootstrap CI.
:mod:`.vtk_peer`  pyvista/VTK forward rendering of the same scene and lights.
:mod:`.schema`    the documented ``results.json`` schema and its checker.
:mod:`.report`    JSON, CSV, the table and ``report.md`` (atomic writes).
:mod:`.summary`   the summary block at the top of ``report.md``.
:mod:`.charts`    the four PNG charts.
"""
