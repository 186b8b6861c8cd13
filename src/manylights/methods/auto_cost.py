"""``method="auto"``'s cost model: predicted seconds of a method from measured throughput.

Every cost is counted in *units*: one brute-force pixel-light evaluation of the scene's
own kernel build. A :class:`Calibration` measures the seconds per unit on this device
for that build (:func:`calibrate`, a short brute-force run on a seeded sample of the
scene's pixels); each method's work, in units, is its work measure × a constant:

==============================  ==============================================  ======
method                          work (``P`` foreground pixels, ``N`` lights)    const
==============================  ==============================================  ======
brute                           ``P · N``                                       1
tiled / clustered shade         ``P · mean_lights_per_pixel · K_LIST``          0.9
tiled / clustered cull          ``lists · N · K_CULL``                          4
lightcuts per tile              ``P · cut_mean · (K_NODE + 2**strata)``         17
lightcuts shared cuts, select   ``blocks · VEC · cut_mean · K_SELECT``          18
lightcuts shared cuts, shade    ``P · virtual_lights_mean · K_LIST`` (× 1.2     0.9
                                with ``horizon_spread``, :data:`K_SPREAD`)
stochastic                      ``P · samples · depth_mean · K_STEP``           6
light tree build (host, s)      ``N · TREE_S_PER_LIGHT`` (unless already built) 1.9e-6
==============================  ==============================================  ======

The constants were fitted on this project's 2-core AVX-512 box under PoCL 3.1 (CPU
seconds of every ``"auto"`` preset at 320×240 with 1e4 "clusters" lights, within ~30 %
of each measured time); on another kind of device their ratios to brute force may differ,
which only moves the choice between candidates whose predictions are close.

Before the pilot a method's work measure is a *prior* (:func:`prior_measures`): a
shared cut of ``min(max_cut, N, PRIOR_CUT · √N)`` nodes (:data:`PRIOR_CUT`), its virtual
lights at most ``N``, a sample descends ``log2(N / samples) − 1`` levels, a
light list holds the lights whose influence sphere holds a sampled pixel; after the pilot
it is what the pilot measured (:func:`pilot_measures`).

Calibrations are kept per device, precision and kernel build: in this process and, so
that separate processes decide alike on one machine and pay the measurement once, as
JSON in :func:`cache_dir` (``$MANYLIGHTS_CACHE_DIR``, else ``$XDG_CACHE_HOME/manylights``
or ``~/.cache/manylights``; ``MANYLIGHTS_CACHE_DIR=off`` keeps them in memory only).
The file is named by the device, so a machine shared across devices keeps one each.

On a CPU device (PoCL) the calibration run is timed in process CPU seconds over the
device's compute units, not wall seconds: on a shared, loaded machine (this project's
2-core box runs several jobs) wall time varies several-fold from run to run, CPU time
does not, and a calibration taken once stands for later runs. Predicted seconds are
then those of an idle machine.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pyopencl as cl

from ..io.files import write_json
from ..pixels import foreground_index, select_pixels
from ..records import Lights
from . import shared_cut_options
from .light_lists import influence_radii
from .protocol import ShadeRequest, run_method

K_LIST, K_CULL, K_NODE, K_SELECT, K_STEP = 0.9, 4.0, 17.0, 18.0, 6.0
#: A shared-cut virtual light shaded with its node's spread (``horizon_spread``) costs
#: this many plain ones (measured: 1920x1080, 1e6 lights, the shade pass's seconds per
#: virtual light at the same written levels, back to back, best of 3: glossy seed 1 1.12,
#: clusters seed 0 1.22, windowed seed 0 1.18-1.26).
K_SPREAD = 1.2
TREE_S_PER_LIGHT = 1.9e-6
#: Seconds a candidate's pilot run costs besides its work: its kernels' builds (0.1–0.2 s
#: from PoCL's cache, 0.5–1 s for a scene's new build), launches and packing (measured:
#: ~0.3 CPU s per candidate in a fresh process on a new scene).
EVAL_FIXED_S = 0.3
#: … and per light: a light-tree method packs and uploads the tree for each setting, a
#: list method uploads and culls the lights (measured ~1.4 CPU s per lightcuts pilot run
#: at 1e6 lights, 4096 pilot pixels).
EVAL_S_PER_LIGHT = 7e-7
#: The pilot's budget: pilot runs stop once their predicted seconds would pass this share
#: of the best predicted render found so far (or OVERHEAD_FLOOR_S, if more): issue 12's
#: "≤ 15 % of the render at 1080p × 1e6 lights, ≤ 1 s under 1e10 pixel-lights".
OVERHEAD_SHARE, OVERHEAD_FLOOR_S = 0.15, 1.0
#: Candidates a pilot is counted to run when deciding whether to run one at all: brute
#: force predicted under the truth pixels plus this many runs is chosen with no pilot.
PILOT_RUNS = 3
#: Cost of a float64 pixel-light evaluation in units (measured 2.5 here).
FLOAT64_UNITS = 2.5
#: Pixel-light evaluations of one calibration run (≈ 40 ms here).
CALIBRATION_WORK = 2e7
#: Most lights of the calibration run (a seeded subset of the scene's).
CALIBRATION_LIGHTS = 8192
#: Bumped when the calibration's meaning changes (old files are then measured again).
CALIBRATION_VERSION = 3
TREE_METHODS = ("lightcuts", "stochastic")
LIST_METHODS = ("tiled", "clustered")
#: The work measures a pilot run reports, by method (:func:`work_units` reads them).
MEASURES = {
    "lightcuts": ("cut_mean", "virtual_lights_mean", "tiles"),
    "stochastic": ("depth_mean", "tiles"),
    "tiled": ("mean_lights_per_pixel", "lists"),
    "clustered": ("mean_lights_per_pixel", "lists"),
}


@dataclass(frozen=True)
class Calibration:
    """Seconds per unit (one brute-force pixel-light evaluation) of a kernel build."""

    s_per_unit: float
    device: str
    build: str
    px_lights: int  # work of the timed run
    measured_at: str  # UTC, ISO 8601
    clock: str = "wall time"  # how the run was timed (see measure)
    source: str = "measured"  # "measured", "memory", "disk" or "given"
    path: str = ""

    def report(self) -> dict:
        return asdict(self)


#: In-process calibrations by key (:func:`calibration_key`).
CALIBRATIONS: dict[str, Calibration] = {}


def cache_dir() -> Path | None:
    """Where calibrations are kept on disk (None: ``MANYLIGHTS_CACHE_DIR=off``)."""
    given = os.environ.get("MANYLIGHTS_CACHE_DIR")
    if given is not None:
        return None if given.strip().lower() in ("off", "") else Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "manylights"


def calibration_key(request: ShadeRequest) -> tuple[str, str, str]:
    """``(device, build, key)``: the device, the kernel build brute force would run, and
    a digest of both (with the precision and :data:`CALIBRATION_VERSION`)."""
    device = request.device.describe()
    build = f"{request.precision} {request.kernel_config().describe()}"
    digest = hashlib.blake2b(f"{CALIBRATION_VERSION}|{device}|{build}".encode(), digest_size=10)
    return device, build, digest.hexdigest()


def _file(device: str) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    name = hashlib.blake2b(device.encode(), digest_size=6).hexdigest()
    return folder / f"calibration-{name}.json"


def _read(path: Path | None) -> dict:
    if path is None or not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # a damaged cache file is measured again, not trusted
        return {}
    return doc if isinstance(doc, dict) else {}


def calibrate(request: ShadeRequest) -> Calibration:
    """The calibration of ``request``'s device and brute-force build: from this process,
    else from disk, else measured (and kept in both)."""
    device, build, key = calibration_key(request)
    if key in CALIBRATIONS:
        found = CALIBRATIONS[key]
        return Calibration(**{**asdict(found), "source": "memory"})
    path = _file(device)
    entry = _read(path).get(key)
    if isinstance(entry, dict) and float(entry.get("s_per_unit", 0)) > 0:
        cal = Calibration(
            float(entry["s_per_unit"]), device, build, int(entry["px_lights"]),
            str(entry["measured_at"]), str(entry.get("clock", "wall time")), "disk", str(path),
        )  # fmt: skip
    else:
        cal = measure(request)
        if path is not None:
            doc = _read(path)
            doc[key] = {k: v for k, v in cal.report().items() if k not in ("source", "path")}
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                write_json(path, doc)
                cal = Calibration(**{**asdict(cal), "path": str(path)})
            except OSError:  # a read-only home: the calibration stays in memory
                pass
    CALIBRATIONS[key] = cal
    return cal


def measure(request: ShadeRequest) -> Calibration:
    """Time brute force on a seeded sample of the foreground pixels (drawn again where
    the image has fewer) and of at most :data:`CALIBRATION_LIGHTS` lights (repeated where
    there are fewer), about :data:`CALIBRATION_WORK` pixel-lights: long enough that
    launches do not count; the first run builds the kernel, the faster of the two after it
    counts. A light count that stays in cache is what the model's constants were fitted
    at (its other methods sum lists and cuts of a few thousand lights); brute force over
    a million lights streams them from memory, which only makes it slower than predicted."""
    device, build, _ = calibration_key(request)
    lights = request.lights
    rng = np.random.default_rng(0)
    if len(lights) > CALIBRATION_LIGHTS:
        keep = np.sort(rng.choice(len(lights), CALIBRATION_LIGHTS, replace=False))
        radius = None if lights.radius is None else lights.radius[keep]
        lights = Lights(lights.position[keep], lights.color[keep], lights.intensity[keep],
                        lights.attenuation, radius, lights.d_min)  # fmt: skip
    n = len(lights)
    fg = foreground_index(request.gbuffer)
    k = int(np.clip(CALIBRATION_WORK // n, 64, 4096)) // 16 * 16
    pick = np.sort(rng.choice(fg, size=k, replace=fg.size < k))
    reps = max(1, math.ceil(CALIBRATION_WORK / (k * n)))
    if reps > 1:
        radius = None if lights.radius is None else np.tile(lights.radius, reps)
        tile = (reps, 1)
        lights = Lights(
            np.tile(lights.position, tile), np.tile(lights.color, tile),
            np.tile(lights.intensity, reps), lights.attenuation, radius, lights.d_min,
        )  # fmt: skip
    gbuffer = select_pixels(request.gbuffer, pick)
    sample = request.derive(gbuffer=gbuffer, lights=lights, progress=False)
    run_method(sample, "brute", {})  # builds the kernel
    dev = request.device.device
    on_cpu = bool(dev.type & cl.device_type.CPU)
    clock = time.process_time if on_cpu else time.perf_counter
    best = math.inf
    for _ in range(2):
        t0 = clock()
        run_method(sample, "brute", {})
        best = min(best, clock() - t0)
    if on_cpu:  # CPU seconds over the device's cores: the idle machine's wall time
        best /= max(int(dev.max_compute_units), 1)
    work = k * len(lights)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    clock_name = "process CPU time / compute units" if on_cpu else "wall time"
    return Calibration(best / work, device, build, work, stamp, clock=clock_name)


def vec_of(request: ShadeRequest) -> int:
    """Pixels per light-tree work-item (4×4 in float32, 2×2 in float64)."""
    return 4 if request.precision == "float64" else 16


#: A shared cut's prior size is at most PRIOR_CUT * sqrt(N) nodes (and max_cut): 63, 200,
#: 632, 1000 from 1e3 to 1e6 lights, under the mean cuts measured up to 1e4 lights (107-152
#: and 185-335 on the bench families at 1080p, seeds 100-101: benchmarks/results/
#: heldout_1080p.jsonl),
#: about them at 1e5 (265-528) and above them at 1e6 (344-677), where the choice between
#: tree settings is made on the pilot. A cut at max_cut (the prior before) made lightcuts
#: look 4x brute force at 1e3 lights and 12 s at 1e4 (windowed; it ran in 3.3 s), so auto
#: never tried it there and chose brute force or a light list, 1.7-2.4x slower. (The cap
#: stays 1000 where max_cut is left to its default, 2000 for shared cuts since session 16.)
PRIOR_CUT = 2.0


def prior_virtual_per_member(options, lights) -> int:
    """Virtual lights a shared cut writes per member, before the pilot: ``2**strata``, or
    half that with a ``strata_threshold`` above 0 (the default), which writes most members
    a level shallower (measured 2.3-2.4 at strata 2 and 4.0 at strata 3, windowed; 1080p,
    1e6 lights, tuning seeds: ``shared_cut_options.STRATA_THRESHOLD``)."""
    strata = shared_cut_options.effective_strata(options, lights)
    threshold = shared_cut_options.effective_strata_threshold(options, lights)
    return 2 ** max(strata - 1, 0) if threshold > 0 else 2**strata


def prior_measures(method, options, request, *, sample_xyz=None, radii=None) -> dict:
    """A method's work measures before the pilot (see the module docstring); ``radii``
    keeps the lights' influence radii by ``epsilon`` between calls."""
    lights = request.lights
    n = len(lights)
    if method == "lightcuts":
        cap = options["max_cut"] or shared_cut_options.DEFAULT_MAX_CUT  # (see PRIOR_CUT)
        cut = min(int(cap), n, int(PRIOR_CUT * math.sqrt(n)))
        virtual = min(cut * prior_virtual_per_member(options, lights), n)
        return {"cut_mean": cut, "virtual_lights_mean": virtual}
    if method == "stochastic":
        depth = max(1.0, math.log2(max(n, 1) / int(options["samples"])) - 1)
        return {"depth_mean": depth}
    if method in ("tiled", "clustered"):
        return {"mean_lights_per_pixel": _list_prior(request, options, sample_xyz, radii)}
    return {}


def _list_prior(request, options, sample_xyz, known) -> float:
    """Mean lights per pixel of a light list, from the lights (up to 4096, seeded) whose
    influence sphere holds one of the sampled pixels; directional lights count whole."""
    lights = request.lights
    eps = options["epsilon"]
    known = {} if known is None else known
    if eps not in known:
        known[eps] = influence_radii(lights, request.materials, request.gbuffer, eps)
    radii = known[eps]
    centres = lights.position[lights.is_point, :3].astype(np.float64)
    n_point = centres.shape[0]
    n_other = len(lights) - n_point
    if n_point == 0 or sample_xyz is None or len(sample_xyz) == 0:
        return float(len(lights))
    rng = np.random.default_rng(1)
    take = np.sort(rng.choice(n_point, size=min(n_point, 4096), replace=False))
    d2 = ((sample_xyz[:, None, :] - centres[take][None, :, :]) ** 2).sum(axis=2)
    share = float(np.mean(d2 <= radii[take][None, :] ** 2))
    return share * n_point + n_other


def work_units(method, options, measures, request, *, pixels: int, scale: float) -> float:
    """Units of work of ``method`` with ``options`` over ``pixels`` foreground pixels,
    from its work ``measures``; ``scale`` turns the pilot's list/tile counts into the
    image's."""
    lights = request.lights
    if method == "brute":
        return float(pixels) * len(lights)
    if method in LIST_METHODS:
        n_point = int(lights.is_point.sum())
        tile = int(options["tile_size"])
        lists = measures.get("lists")
        lists = (
            lists * scale
            if lists is not None
            else pixels / tile**2 * (4 if method == "clustered" else 1)
        )
        return pixels * measures["mean_lights_per_pixel"] * K_LIST + lists * n_point * K_CULL
    if method == "lightcuts":
        cut = measures["cut_mean"]
        cut_block = shared_cut_options.effective_cut_block(options, request.lights)
        if cut_block == 1:
            strata = shared_cut_options.effective_strata(options, request.lights)
            return pixels * cut * (K_NODE + 2**strata)
        blocks = measures.get("tiles")
        block_px = (cut_block * math.isqrt(vec_of(request))) ** 2
        blocks = blocks * scale if blocks is not None else pixels / block_px
        select = blocks * vec_of(request) * cut * K_SELECT
        spread = K_SPREAD if shared_cut_options.effective_horizon_spread(options, lights) else 1.0
        return select + pixels * measures["virtual_lights_mean"] * K_LIST * spread
    if method == "stochastic":
        return pixels * int(options["samples"]) * max(measures["depth_mean"], 1.0) * K_STEP
    raise ValueError(f"auto has no cost model for method={method!r}")


#: Each method's accuracy option and the most its error can fall per factor of it:
#: ``error ∝ value ** power`` at best (stochastic: ∝ 1/samples, faster than the
#: stratified ~samples^-0.85 measured; a list's epsilon and a cut's threshold: ∝ value).
KNOBS = {"stochastic": ("samples", -1.0), "tiled": ("epsilon", 1.0),
         "clustered": ("epsilon", 1.0), "lightcuts": ("error_threshold", 1.0)}  # fmt: skip


#: Methods whose errors at one setting are alike: tiled and clustered lists of one epsilon
#: drop much the same light (measured 0.171 vs 0.181 and 0.042 vs 0.040 rel-RMSE): one's
#: error, divided by SIBLING_LEEWAY, stands for the other's least.
SIBLINGS = {"tiled": "clustered", "clustered": "tiled"}
SIBLING_LEEWAY = 2.0


def optimistic_error(method, options, other, other_options, error) -> float | None:
    """The least error ``method`` with ``options`` can have, given ``error`` measured with
    ``other_options`` of the same method differing only in its accuracy option (None
    where they differ otherwise, or the option is not a number)."""
    kin = SIBLINGS.get(method)
    if method not in KNOBS or other not in (method, kin):
        return None
    knob, power = KNOBS[method]
    same = {k: v for k, v in options.items() if k != knob}
    if same != {k: v for k, v in other_options.items() if k != knob}:
        return None
    a, b = options[knob], other_options[knob]
    if not (isinstance(a, (int, float)) and isinstance(b, (int, float))) or a <= 0 or b <= 0:
        return None
    # towards more accuracy the error falls by at most that; towards less, it does not fall
    return float(error) * min((a / b) ** power, 1.0) / (SIBLING_LEEWAY if other != method else 1)


#: Entries a light list method's lists may hold in all (its int32 offsets).
MAX_LIST_ENTRIES = 2**31


def list_entries(measures: dict, request: ShadeRequest, *, scale: float) -> float:
    """Light-list entries a list method would hold on the image, from its pilot run's
    ``measures``: the mean point lights per pixel times the image's lists (a pixel's list
    is its tile's, so the pixel-weighted mean stands for the lists')."""
    lights = request.lights
    per_list = measures["mean_lights_per_pixel"] - (len(lights) - int(lights.is_point.sum()))
    return max(per_list, 0.0) * measures.get("lists", 0) * scale


def eval_seconds(request: ShadeRequest) -> float:
    """Seconds a pilot run costs besides its share of the work."""
    return EVAL_FIXED_S + len(request.lights) * EVAL_S_PER_LIGHT


def tree_seconds(request: ShadeRequest) -> float:
    """Host seconds of building the light tree of ``request``'s lights."""
    return len(request.lights) * TREE_S_PER_LIGHT
