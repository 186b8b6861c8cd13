"""File input and output: images, G-buffer EXRs, scene files, mesh and light-table files.

Modules: :mod:`~manylights.io.image` (PNG/EXR images, tone mapping),
:mod:`~manylights.io.exr` with :mod:`~manylights.io.exr_channels` and
:mod:`~manylights.io.exr_pixels` (G-buffer EXRs from any renderer),
:mod:`~manylights.io.scenefile` (TOML/JSON scene files), :mod:`~manylights.io.inputfiles`
with :mod:`~manylights.io.plyfile` (mesh and ``.npy`` light-table files), and
:mod:`~manylights.io.files` (atomic writes and strict JSON, which every output goes through).
"""
