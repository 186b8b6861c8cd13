"""``method="auto"``'s pilot: a mosaic of full-resolution windows, truth pixels spread
over all of its windows, and a rel-RMSE estimate with a bound that resamples windows.

Why windows (:func:`manylights.pixels.window_mosaic`): tiles and shared-cut blocks keep
their size. Why the truth pixels are a *systematic* sample of the mosaic's foreground in
window order (every ``k``-th, from a seeded start, within a seeded order per window):
each window gets its share of truth pixels in proportion to its foreground, so the
estimate weighs the image's regions as the image does, and no few windows hold them all.
Why the bound resamples *windows* (a cluster bootstrap), not pixels: pixels of one window
share a cut, so their errors are correlated; resampling pixels as if independent narrowed
the bound around whatever the few windows held (issue 12: a pilot bound of 1.09 % for an
image at 0.64 %).

A candidate *meets* ``max_error`` (:func:`meets`) when that bound is at most ``max_error``
and at most :data:`TAIL_SHARE` of the truth pixels (rounded down) are more than
:data:`TAIL_FACTOR` × ``max_error`` off (:func:`manylights.metrics.per_pixel_rel_error`):
issue 12's target is both a rel-RMSE and a tail (≥ 99 % of pixels within 2 % for 1 %),
and a setting can meet the first and not the second (the lightcuts default on a windowed
scene: 1.07 % and 97.9 %; on a volume scene 0.38 % and 98.8 %). With 256 truth pixels
that allows 2: a setting with 2 % of its pixels in the tail passes with probability
about 0.24, one with 0.5 % fails with about 0.14.

Truth pixels are shaded in :data:`STAGES` (each a systematic sub-sample: the first is
spread over the whole mosaic too): a candidate whose bound on the first stage is already
at most :data:`DECISIVE` × ``max_error`` is accepted without the rest, which are shaded
only when a decision needs them (then every candidate is judged on all of them).
"""

from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..lighttree_moments import get_centroids
from ..lighttree_pack import get_packed
from ..lighttree_spread import get_covariances, get_variances
from ..metrics import per_pixel_rel_error, rel_rmse
from ..pixels import foreground_index, select_pixels, window_mosaic
from . import lightcuts, shared_cut_options
from .auto_cost import TREE_METHODS
from .block_pixels import prepare_ahead
from .protocol import ShadeRequest, run_method
from .tree_driver import tile_side, tree_buffers
from .virtual_lights import get_virtual_lights, table_buffers

#: Edge of the pilot's windows in pixels: a multiple of every screen tile and block the
#: methods use by default (4x4 tiles, 16x16 shared-cut blocks), so they see full-size ones;
#: larger where the lightcuts default's blocks are (:func:`pilot_window`).
PILOT_WINDOW = 16
#: Truth pixels are shaded in this many stages (the first decides the clear cases).
STAGES = 2
#: A bound on the first stage this far under max_error accepts without the rest.
DECISIVE = 0.8
#: Bootstrap resamples of the windows.
N_BOOT = 400
#: The tail: a truth pixel more than TAIL_FACTOR x max_error off counts against a candidate,
#: which may have at most TAIL_SHARE of them (of the truth pixels shaded, rounded down).
TAIL_FACTOR = 2.0
TAIL_SHARE = 0.01


@dataclass
class Pilot:
    """The pilot mosaic and its truth pixels (shaded lazily, by stage)."""

    request: ShadeRequest  # the pilot's request (the mosaic as its G-buffer)
    scale: float  # image foreground pixels per pilot foreground pixel
    whole: bool  # the mosaic is the whole image
    pick: np.ndarray  # flat mosaic indices of the truth pixels, in stage order
    window: np.ndarray  # the window of each truth pixel
    stage_end: tuple[int, ...]  # cumulative truth pixels per stage
    precision: str  # of the truth
    truth: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    truth_s: float = 0.0  # seconds spent shading truth

    @property
    def shaded(self) -> int:
        return self.truth.shape[0]

    def shade_truth(self, upto: int) -> None:
        """Shade truth pixels up to ``upto`` (a stage end) by brute force."""
        if upto <= self.shaded:
            return
        t0 = time.perf_counter()
        sample = select_pixels(self.request.gbuffer, self.pick[self.shaded : upto])
        exact = self.request.derive(gbuffer=sample, precision=self.precision, progress=False)
        got = run_method(exact, "brute", {}).image[0].astype(np.float64)
        self.truth = np.concatenate([self.truth, got])
        self.truth_s += time.perf_counter() - t0

    def level(self) -> float:
        """RMS radiance of the truth shaded so far."""
        return float(np.sqrt(np.mean(np.sum(self.truth**2, axis=1))))


def pilot_window(request: ShadeRequest) -> int:
    """Edge of the pilot's windows for ``request``: :data:`PILOT_WINDOW`, or the lightcuts
    default's blocks where larger (windowed lights': 24x24 pixels in float32), so that the
    render auto most likely chooses sees whole blocks. With 16-pixel windows each of those
    blocks took parts of up to four windows far apart in the image, and its cut was theirs
    together: windowed seed 1110's pilot measured 2058 nodes and 7326 virtual lights a
    pixel for the default against the render's 1105 and 2697, predicted 34.7 s for an 11 s
    render, and its runs took 2.3 s."""
    side = tile_side(request.kernel_config().vec)
    block = shared_cut_options.effective_cut_block(lightcuts.DEFAULTS, request.lights) * side
    return max(PILOT_WINDOW, block)


def make_pilot(request, *, pilot_pixels, truth_pixels, seed, precision) -> Pilot | None:
    """The pilot of ``request`` (None if its windows hold no foreground pixel)."""
    edge = pilot_window(request)
    # (pilot_pixels counts PILOT_WINDOW-sized windows: larger ones keep their number, which
    # the bound resamples; 24-pixel windows in 16384 pixels were 28, and seed 1106's bound
    # 0.64 % against 0.41 % with 64)
    pixels = int(pilot_pixels) * edge * edge // (PILOT_WINDOW * PILOT_WINDOW)
    mosaic, scale = window_mosaic(request.gbuffer, pixels, edge)
    whole = mosaic is request.gbuffer
    fg = foreground_index(mosaic)
    if fg.size == 0:
        return None
    h, w = mosaic.shape
    if whole:  # (not a mosaic: cells of the window's size stand for its windows)
        gx = -(-w // edge)
    else:
        gx = w // edge
    rows, cols = np.divmod(fg, w)
    win = (rows // edge) * gx + cols // edge
    rng = np.random.default_rng(seed)
    # window order, a seeded order within each window, then every k-th from a seeded start
    order = np.lexsort((rng.random(fg.size), win))
    k = min(int(truth_pixels), fg.size)
    step = fg.size / k
    take = order[(rng.random() * step + step * np.arange(k)).astype(np.int64)]
    # stages: interleaved sub-samples (stage j takes every STAGES-th pick from j)
    stage_of = np.arange(k) % STAGES
    staged = np.concatenate([take[stage_of == j] for j in range(STAGES)])
    ends = tuple(int(np.sum(stage_of <= j)) for j in range(STAGES))
    on_pilot = request.derive(gbuffer=mosaic, progress=False)
    return Pilot(on_pilot, scale, whole, fg[staged], win[staged], ends, precision)


def pilot_error(pilot: Pilot, image: np.ndarray, seed: int, *, max_error: float) -> dict:
    """rel-RMSE of a pilot run's ``image`` over the truth shaded so far, the 95th
    percentile of rel-RMSE over bootstrap resamples of the windows (``upper95``), and
    ``tail_pixels``: how many truth pixels are more than TAIL_FACTOR x ``max_error`` off."""
    n = pilot.shaded
    got = image.reshape(-1, 3)[pilot.pick[:n]].astype(np.float64)
    truth = pilot.truth
    err2 = np.sum((got - truth) ** 2, axis=1)
    ref2 = np.sum(truth**2, axis=1)
    _, inverse = np.unique(pilot.window[:n], return_inverse=True)
    e_w = np.bincount(inverse, err2)
    r_w = np.bincount(inverse, ref2)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, e_w.size, (N_BOOT, e_w.size))
    num, den = e_w[idx].sum(axis=1), r_w[idx].sum(axis=1)
    vals = np.sqrt(num / np.where(den > 0, den, 1.0))
    return {
        "rel_rmse": rel_rmse(got, truth),
        "rel_rmse_upper95": float(np.percentile(vals, 95)),
        "tail_pixels": int(np.sum(per_pixel_rel_error(got, truth) > TAIL_FACTOR * max_error)),
        "truth_pixels": int(n),
        "windows": int(e_w.size),
    }


def meets(err: dict, max_error: float) -> bool:
    """Whether a :func:`pilot_error` meets ``max_error``: its bound, and its tail (at most
    TAIL_SHARE of the truth pixels beyond TAIL_FACTOR x ``max_error``)."""
    allowed = int(TAIL_SHARE * err["truth_pixels"])
    return err["rel_rmse_upper95"] <= max_error and err["tail_pixels"] <= allowed


def verdict(err: dict, max_error: float, truth_pixels: int) -> str:
    """:func:`meets`'s reasons in words, for an error measured on ``truth_pixels``."""
    allowed = int(TAIL_SHARE * truth_pixels)
    return (f"pilot error bound {err['rel_rmse_upper95']:.3g} <= {max_error:g}, "
            f"{err['tail_pixels']} of {truth_pixels} truth pixels over "
            f"{TAIL_FACTOR * max_error:g} off (at most {allowed})")  # fmt: skip


def judge(pilot: Pilot, image: np.ndarray, max_error: float, seed: int) -> dict:
    """:func:`pilot_error` on the truth shaded so far, if it is decisive (its bound at most
    ``DECISIVE * max_error``, no truth pixel in the tail), else on all stages (shading the
    rest)."""
    err = pilot_error(pilot, image, seed, max_error=max_error)
    clear = err["rel_rmse_upper95"] <= DECISIVE * max_error and err["tail_pixels"] == 0
    if not clear and pilot.shaded < pilot.stage_end[-1]:
        pilot.shade_truth(pilot.stage_end[-1])
        err = pilot_error(pilot, image, seed, max_error=max_error)
    return err


#: The threads :func:`tree_ahead` prepares the render on: the tree, and the blocks.
TREE_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="manylights-auto-tree")


def tree_ahead(request: ShadeRequest, listed) -> Future | None:
    """Prepare the lightcuts default's render on two host threads while the pilot shades
    its truth pixels, if a tree method is among ``listed`` (``(name, preset)``):

    - on one, the tree and records (:func:`manylights.lighttree_pack.get_packed`, cached per
      light set, so the pilot's lightcuts runs and the render find them), the node
      centroids and covariances where its virtual lights need them, the virtual-light
      table (:func:`.virtual_lights.get_virtual_lights`, cached per tree) and the device
      copies of all of these (kept per array: :func:`.virtual_lights.table_buffers`);
      single-threaded NumPy, 0.8-1.2 s at 1e6 lights, the covariances 0.3-0.5 s more;
    - on the other, the image's blocks, lanes and packed pixels
      (:func:`.block_pixels.prepare_ahead`: 0.3-0.6 s at 1920x1080), which the render's
      :class:`.block_pixels.BlockPixelsJob` takes. Without them, the render did these on the
      critical path after the pilot, where a lightcuts call alone overlaps them with its
      tree build.

    The truth's brute-force kernel (8 work-groups for 128 pixels) and the mosaic leave
    room for them on two cores. Await the tree (:func:`await_tree`) before anything else
    uses it: a second build beside it would be wasted work. Returns the tree's future.
    """
    if not any(name in TREE_METHODS for name, _ in listed):
        return None
    d = lightcuts.DEFAULTS
    cfg = request.kernel_config()
    cut_block = shared_cut_options.effective_cut_block(d, request.lights)
    if cut_block > 1 and request.gbuffer.foreground.any():
        prepare_ahead(TREE_POOL, request.gbuffer, cut_block=cut_block, vec=cfg.vec,
                      dtype=cfg.dtype)  # fmt: skip
    return TREE_POOL.submit(_build_ahead, request, cfg.dtype, d)


def _build_ahead(request: ShadeRequest, dtype, d: dict):
    """:func:`tree_ahead`'s tree work for the lightcuts defaults ``d``."""
    lights = request.lights
    strata = shared_cut_options.effective_strata(d, lights)
    eye = request.gbuffer.eye
    tree, (nodes, leaves), _ = get_packed(
        lights, eye, dtype, seed=d["tree_seed"], strata=strata, estimate=d["estimate"]
    )
    spread = shared_cut_options.effective_horizon_spread(d, lights)
    mixture = shared_cut_options.window_mixture(lights, d["estimate"], spread)
    if spread or mixture:
        get_centroids(tree, lights)
        (get_covariances if spread else get_variances)(tree, lights)
    tree_buffers(request, nodes, leaves, dtype)  # (kept: the nodes' and leaves' copies)
    vls = get_virtual_lights(tree, lights, nodes, leaves, dtype, d["estimate"], spread, mixture)
    table_buffers(request.device, vls)


def await_tree(ahead: Future | None, parts: dict) -> None:
    """Wait for :func:`tree_ahead`'s build, the wait counted in ``parts["tree"]``. A build
    that failed is left to the method that needs the tree, which raises its own error."""
    if ahead is None:
        return
    t0 = time.perf_counter()
    try:
        ahead.result()
    except Exception:  # (the run that needs the tree reports what is wrong with it)
        pass
    parts["tree"] += time.perf_counter() - t0
