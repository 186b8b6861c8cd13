"""The OpenCL side: device choice and program builds, kernel interfaces, host↔kernel layouts.

Modules: :mod:`~manylights.device.runtime` (devices, contexts, the program cache),
:mod:`~manylights.device.kernel_interface` (one declaration per ``__kernel``),
:mod:`~manylights.device.kernel_config` (build options and scene specializations),
:mod:`~manylights.device.layout` (the records shared with ``kernels/layout.h``),
:mod:`~manylights.device.buffers` (device buffers and their size checks) and
:mod:`~manylights.device.fma_peak` (the device's FMA ceiling for the benchmark).
The kernels' sources stay in ``manylights/kernels/`` (package data).
"""
