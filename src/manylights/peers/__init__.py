"""Peer implementations the benchmark compares against (the FMA peak it puts them against
is :mod:`manylights.device.fma_peak`).

* :mod:`.numba_brute` — ``shade_numba``: the Numba loop a Python user would write
  (optional dependency, imported lazily).
* :mod:`.c_brute` — ``shade_c``: plain C with OpenMP, built with gcc at first use.

Each peer takes the same records as :func:`manylights.shade` and packs them with
:mod:`manylights.device.layout`, so every implementation gets identical float32 inputs.
"""
