"""Property-based tests (hypothesis): random small scenes, OpenCL == reference, always finite.

Scenes are tiny (≤ 3 × 4 pixels, ≤ 6 lights) so each example is milliseconds. The
tolerances are the stability suite's (``manylights.stability.run.TOLERANCE``: float32
1e-4, float64 1e-10 max per-pixel relative error). Drawn scenes stay clear of the
documented float32 limits (``manylights stability`` measures those), by construction or
by ``assume``:

* lights ≥ 0.6 from every surface point, eye ≤ ~6 away (``|x − eye|·2^-24 / d`` ≤ 1e-6);
* ``|N·L| ≥ 1e-3`` for every pixel-light pair (the ``[N·L > 0]`` gate is decided exactly);
* ``|L + V| ≥ 1e-2`` (Blinn-Phong's H well defined) and shininess 0 or in [1, 256]
  (``x^s`` conditioning ``s·2^-24``; ``s < 1`` is ill-conditioned near ``x = 0``);
* windowed lights not within 1e-3 of their radius (``1 − (d/r)^4`` well conditioned).

The general kernel (``specialize=False``) is used for the comparisons, so the number of
distinct kernel builds stays small; specialization is checked in ``test_specialize.py``.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import manylights as ml
from manylights.conventions import SPECULARS
from manylights.methods import names
from manylights.metrics import max_rel_error
from manylights.stability import run as stability_run

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: examples are already tiny
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
unit_float = st.floats(-1, 1, allow_nan=False, allow_subnormal=False)


@st.composite
def scenes(draw, attenuation=None, safe=True):
    """A small random scene; ``safe`` keeps it clear of the documented limits."""
    h, w = draw(st.integers(1, 3)), draw(st.integers(1, 4))
    n_mat = draw(st.integers(1, 3))
    ids = np.array(draw(st.lists(st.integers(-1, n_mat - 1), min_size=h * w, max_size=h * w)))
    pos = np.array(
        draw(
            st.lists(st.tuples(unit_float, unit_float, unit_float), min_size=h * w, max_size=h * w)
        )
    )
    pos[:, 2] *= 0.2
    raw_n = np.array(
        draw(
            st.lists(st.tuples(unit_float, unit_float, unit_float), min_size=h * w, max_size=h * w)
        )
    )
    scale = 10.0 ** np.array(draw(st.lists(st.integers(-20, 20), min_size=h * w, max_size=h * w)))
    zero_normal = np.array(draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w)))
    assume(np.all((np.linalg.norm(raw_n, axis=1) >= 0.1) | zero_normal))
    nrm = np.where(zero_normal[:, None], 0.0, raw_n * scale[:, None])
    eye = np.array([0.3, 0.2, 4.0]) + np.array(draw(st.tuples(unit_float, unit_float, unit_float)))
    gb = ml.GBuffer(
        pos.reshape(h, w, 3).astype(np.float32),
        nrm.reshape(h, w, 3).astype(np.float32),
        ids.reshape(h, w),
        eye,
    )
    n = draw(st.integers(0, 6))
    att = attenuation or draw(st.sampled_from(["none", "inverse_square", "windowed"]))
    xy = (
        np.array(draw(st.lists(st.tuples(unit_float, unit_float), min_size=n, max_size=n))).reshape(
            n, 2
        )
        * 2
    )
    z = np.array(draw(st.lists(st.floats(0.8, 3.0), min_size=n, max_size=n)))
    z *= np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n)))
    is_dir = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool)
    lpos = np.c_[xy, z, (~is_dir).astype(float)]
    if not safe and n and draw(st.booleans()):
        lpos[0] = [*gb.position[0, 0], 1.0]  # a point light exactly on a pixel (d = 0)
    radius = (
        np.array(draw(st.lists(st.floats(0.5, 4.0), min_size=n, max_size=n)))
        if att == "windowed"
        else None
    )
    colors = np.array(
        draw(st.lists(st.tuples(*[st.floats(0, 1)] * 3), min_size=n, max_size=n))
    ).reshape(n, 3)
    intensity = np.array(draw(st.lists(st.floats(0, 2), min_size=n, max_size=n)))
    lights = ml.Lights(lpos, colors, intensity, attenuation=att, radius=radius)
    shin = st.one_of(st.sampled_from([0.0, 1.0, 2.0, 8.5, 16.0, 64.0]), st.floats(1.0, 256.0))
    cols = [
        st.lists(st.tuples(*[st.floats(0, 1)] * 3), min_size=n_mat, max_size=n_mat)
        for _ in range(3)
    ]
    mats = ml.Materials(
        *(draw(c) for c in cols), draw(st.lists(shin, min_size=n_mat, max_size=n_mat))
    )
    options = {
        "specular": draw(st.sampled_from(SPECULARS)),
        "ambient_light": draw(st.tuples(*[st.floats(0, 1)] * 3)),
        "background": draw(st.tuples(*[unit_float] * 3)),
    }
    if safe:
        assume(_clear_of_limits(gb, lights))
    return gb, lights, mats, options


def _clear_of_limits(gb, lights) -> bool:
    fg = gb.foreground.reshape(-1)
    x = gb.position.reshape(-1, 3)[fg].astype(np.float64)
    nrm = gb.normal.reshape(-1, 3)[fg].astype(np.float64)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    if x.size == 0 or len(lights) == 0:
        return True
    p = lights.position
    to_l = np.where(lights.is_point[None, :, None], p[None, :, :3] - x[:, None], p[None, :, :3])
    d = np.linalg.norm(to_l, axis=2)
    l_dir = to_l / d[..., None]
    v = gb.eye - x
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    n_dot_l = np.einsum("pk,plk->pl", nrm, l_dir)
    ok = np.all((np.abs(n_dot_l) >= 1e-3) | (np.linalg.norm(nrm, axis=1) == 0)[:, None])
    ok &= np.all(np.linalg.norm(l_dir + v[:, None], axis=2) >= 1e-2)
    if lights.radius is not None:
        ratio4 = (d / lights.radius) ** 4
        ok &= np.all((np.abs(1 - ratio4) >= 1e-3) | ~lights.is_point[None, :])
    return bool(ok)


@SETTINGS
@given(scenes())
def test_float32_general_kernel_matches_reference(scene):
    gb, lights, mats, opts = scene
    out = ml.shade(gb, lights, mats, specialize=False, **opts)
    assert np.all(np.isfinite(out))
    assert (
        max_rel_error(out, ml.reference.shade(gb, lights, mats, **opts))
        <= stability_run.TOLERANCE["float32"]
    )


@SETTINGS
@given(scenes())
def test_float64_kernel_matches_reference(scene):
    gb, lights, mats, opts = scene
    out = ml.shade(gb, lights, mats, precision="float64", specialize=False, **opts)
    assert np.all(np.isfinite(out))
    assert (
        max_rel_error(out, ml.reference.shade(gb, lights, mats, **opts))
        <= stability_run.TOLERANCE["float64"]
    )


@settings(SETTINGS, max_examples=15)
@given(scenes(safe=False), st.integers(-10, 20), st.sampled_from([0.0, 0.5, 1e3, 1e4]))
def test_every_output_is_finite(scene, log_intensity, shininess):
    """Anywhere inside the float32 range (lights on pixels, grazing, s up to 1e4): finite.

    Intensities up to 1e20 with ``d_min = 1e-6`` keep every true value below ~1e33.
    """
    gb, lights, mats, opts = scene
    lights = ml.Lights(
        lights.position,
        lights.color,
        lights.intensity * 10.0**log_intensity,
        attenuation=lights.attenuation,
        radius=lights.radius,
        d_min=1e-6,
    )
    mats = ml.Materials(mats.ambient, mats.diffuse, mats.specular, np.full(len(mats), shininess))
    for precision in ("float32", "float64"):
        assert np.all(np.isfinite(ml.shade(gb, lights, mats, precision=precision, **opts)))


@settings(SETTINGS, max_examples=15)
@given(scenes(attenuation="windowed"))
def test_approximate_methods_within_their_stated_error(scene):
    """Every other method: its stated tolerance (or a clear ValueError), never NaN/Inf."""
    gb, lights, mats, opts = scene
    truth = ml.reference.shade(gb, lights, mats, **opts)
    for v in stability_run.variants([m for m in names() if m != "brute"]):
        stats: dict = {}
        try:
            out = ml.shade(gb, lights, mats, method=v.method, stats=stats, **v.options, **opts)
        except ValueError:
            continue
        assert np.all(np.isfinite(out)), v.label
        assert max_rel_error(out, truth) <= stability_run.stated_tolerance(v, stats, truth), v.label
