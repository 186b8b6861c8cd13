"""Run the stability cases against every method: the (case × variant) verdicts.

Variants are every registered method (:func:`manylights.methods.names`) with its
defaults in float32, then each of its ``"stability"`` presets (brute force: its float64,
general and naive builds; light lists: a small ``epsilon``; lightcuts: shared cuts), so a
registered method gets its rows with no change here.

Verdicts (per case × variant), from the largest per-pixel relative error against float64
truth (:func:`manylights.metrics.max_rel_error`, floor :data:`manylights.metrics.REL_FLOOR`
× the image's RMS for pixels black in the truth), against a tolerance fixed before the run
(never scaled by what the method reports about itself):

``ok``
    finite, error ≤ the variant's tolerance: :data:`TOLERANCE` for exact methods (and
    for culling without ``epsilon``, exact for windowed lights); for an approximate
    method the float32 tolerance plus the relative error the user asked for through its
    option (``Method.error_option``), else (or where a preset says that error does not
    hold) :data:`APPROXIMATE_DEFAULT`.
``limit``
    finite, error above the tolerance but within the case's documented limit.
``refused``
    the method raised the exception that a rule of :mod:`.refusals` says it raises for
    this input (type and message); any other exception is a FAIL, and so is a listed
    refusal that did not happen.
``FAIL``
    NaN/Inf, an unexpected exception, an error beyond tolerance and documented limit, or a
    stated ``stats["error_bound"]`` (absolute, per channel) that the error exceeds.

A stated ``error_bound`` more than :data:`LOOSE_FACTOR` × the measured absolute error is
reported as a finding (``Row.finding``; the report lists them): a bound that loose says
little about the image.
"""

from __future__ import annotations

import contextlib
import fnmatch
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field

import numpy as np

from .. import methods as registry
from .. import reference, shading
from ..metrics import REL_FLOOR, max_rel_error, rel_rmse
from ..pixels import foreground_index, select_pixels
from . import refusals
from .cases import CASES
from .scenes import Case, Scene

#: Tolerance (max per-pixel relative error) of the exact methods, by precision.
TOLERANCE: dict[str, float] = {"float32": 1e-4, "float64": 1e-10}
#: Tolerance of an approximate method that states no error of its own.
APPROXIMATE_DEFAULT = 5e-2
#: The float64 kernel used as truth must agree with the reference this closely (rel-RMSE).
TRUTH_VALIDATION = 1e-12
#: A stated error_bound this many times the measured absolute error is reported as loose.
LOOSE_FACTOR = 100.0


@dataclass(frozen=True)
class Variant:
    """One column of the table: a method with its precision and build options."""

    label: str
    method: str
    precision: str
    options: dict
    tolerance: float
    tolerance_source: str


def _tolerance(
    method: registry.Method, precision: str, options: dict, stated: bool
) -> tuple[float, str]:
    """A column's tolerance, fixed before the run, and where it comes from (see the
    module docstring); ``options`` are the preset's."""
    if method.exact:
        return TOLERANCE[precision], f"exact, {precision}"
    if not stated:
        return APPROXIMATE_DEFAULT, f"error measured, not bounded: {APPROXIMATE_DEFAULT:g}"
    merged = {**method.options, **options}
    value = merged.get(method.error_option) if method.error_option else None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        source = f"float32 tolerance + option {method.error_option}"
        return TOLERANCE["float32"] + float(value), source
    if "epsilon" in merged:
        if merged["epsilon"] is None:
            return TOLERANCE["float32"], "exact culling without epsilon (windowed lights), float32"
        return APPROXIMATE_DEFAULT, (
            f"epsilon is absolute radiance, not a relative error: default "
            f"{APPROXIMATE_DEFAULT:g} (stats['error_bound'] checked, not added)"
        )
    return APPROXIMATE_DEFAULT, f"no stated relative error: default {APPROXIMATE_DEFAULT:g}"


def variants(methods: Iterable[str] | None = None) -> list[Variant]:
    """The table's columns for ``methods`` (default: every registered method)."""
    out = []
    for name in registry.names() if methods is None else methods:
        m = registry.get(name)
        for preset in (registry.Preset({}, ("stability",)), *m.presets_for("stability")):
            opts = dict(preset.options)
            precision = opts.pop("precision", "float32")
            short = "f32" if precision == "float32" else "f64"
            label = " ".join(filter(None, [name, short, preset.label]))
            tol, source = _tolerance(m, precision, opts, preset.stated_error)
            out.append(Variant(label, name, precision, opts, tol, source))
    return out


def check_error_bound(
    stats: dict, out: np.ndarray, truth: np.ndarray, precision: str, limit=None
) -> tuple[float | None, bool, str]:
    """``(error_bound, violated, finding)`` for a method's stated ``stats["error_bound"]``.

    The bound is absolute radiance per channel at any pixel, on top of rounding. It is
    violated when some channel's error exceeds it by more than rounding can explain: the
    precision's :data:`TOLERANCE`, or the case's documented ``limit`` where larger (both
    relative to ``max(‖r_p‖, floor · RMS‖r‖)`` as in the metric; an absolute limit
    adds itself). It is loose when more than :data:`LOOSE_FACTOR` × the largest error.
    """
    bound = stats.get("error_bound")
    if isinstance(bound, bool) or not isinstance(bound, (int, float)):
        return None, False, ""
    bound = float(bound)
    rel = TOLERANCE[precision]
    absolute = 0.0
    if limit is not None:
        if limit.absolute:
            absolute = limit.bound
        else:
            rel = max(rel, limit.bound)
    flat_truth = truth.reshape(-1, 3)
    norms = np.linalg.norm(flat_truth, axis=1)
    rms = float(np.sqrt(np.mean(norms**2))) if norms.size else 0.0
    scale = np.maximum(norms, REL_FLOOR * rms)[:, None]
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.abs(out.reshape(-1, 3).astype(np.float64) - flat_truth)
        violated = bool(np.any(err > bound + rel * scale + absolute))
    worst = float(err.max()) if err.size else 0.0
    finding = ""
    if bound > 0 and bound > LOOSE_FACTOR * worst:
        ratio = f"{bound / worst:.1e}×" if worst > 0 else "∞×"
        finding = f"stated error_bound {bound:.2g} is {ratio} the measured error {worst:.2g}"
    return bound, violated, finding


@dataclass
class Row:
    """One (case × variant) result; ``max_rel_error`` is None when not computed."""

    case: str
    group: str
    summary: str
    variant: str
    method: str
    precision: str
    max_rel_error: float | None
    nonfinite: int
    verdict: str
    tolerance: float
    bound: float | None = None
    note: str = ""
    error_bound: float | None = None
    finding: str = ""
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


@contextlib.contextmanager
def patched(attrs: dict) -> Iterator[None]:
    """Temporarily set attributes of :mod:`manylights.shading` (e.g. ``PIXEL_TILE``)."""
    old = {k: getattr(shading, k) for k in attrs}
    try:
        for k, v in attrs.items():
            setattr(shading, k, v)
        yield
    finally:
        for k, v in old.items():
            setattr(shading, k, v)


def truth_of(scene: Scene) -> tuple[np.ndarray, str]:
    """Float64 truth of ``scene`` and a note on how it was made (and checked)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if scene.truth == "reference":
            return reference.shade(
                scene.gbuffer, scene.lights, scene.materials, **scene.options
            ), ""
        try:
            truth = shading.shade(
                scene.gbuffer, scene.lights, scene.materials, precision="float64", **scene.options
            )
        except ValueError as exc:  # e.g. a device without fp64
            ref = reference.shade(scene.gbuffer, scene.lights, scene.materials, **scene.options)
            return ref, f"truth: reference (float64 kernel refused: {exc})"
        idx = foreground_index(scene.gbuffer)[: scene.validate_pixels]
        few = select_pixels(scene.gbuffer, idx)
        ref = reference.shade(few, scene.lights, scene.materials, **scene.options)
    check = rel_rmse(truth.reshape(-1, 3)[idx], ref[0])
    if not check <= TRUTH_VALIDATION:
        raise RuntimeError(f"float64 kernel disagrees with the reference: rel-RMSE {check:.3g}")
    return truth, f"truth: float64 kernel (rel-RMSE {check:.1e} vs reference on {idx.size} pixels)"


def known_bug(case: Case, label: str) -> str | None:
    """The known bug of ``case`` whose variant pattern (fnmatch) matches ``label``."""
    for pattern, text in case.known_bug.items():
        if fnmatch.fnmatchcase(label, pattern):
            return text
    return None


def judge(
    err: float, nonfinite: int, tol: float, limit, known_bug: str | None, abs_err: float = 0.0
) -> tuple[str, str, float | None]:
    """``(verdict, note, bound)`` for one result (see the module docstring).

    A limit with ``absolute=True`` bounds ``abs_err`` (the largest absolute error of any
    channel) instead of the relative error.
    """
    bound = None if limit is None else limit.bound
    within_limit = limit is not None and (
        abs_err <= limit.bound if limit.absolute else err <= limit.bound
    )
    if nonfinite:
        verdict, note = "FAIL", f"{nonfinite} NaN/Inf values"
    elif err <= tol:
        verdict, note = "ok", ""
    elif within_limit:
        kind = "absolute " if limit.absolute else ""
        verdict, note = "limit", f"{limit.reason} ({kind}bound {limit.bound:.2g})"
    else:
        verdict = "FAIL"
        note = f"max rel error {err:.3g} > tolerance {tol:g}"
        if limit is not None:
            got = f"abs. error {abs_err:.3g}" if limit.absolute else "it"
            note += f", and {got} > documented bound {limit.bound:.3g}"
    return (*with_known_bug(verdict, note, known_bug), bound)


def with_known_bug(verdict: str, note: str, known_bug: str | None) -> tuple[str, str]:
    """``(verdict, note)`` with the known bug named (or flagged as perhaps fixed)."""
    if known_bug:
        note = (
            f"{note}; known bug: {known_bug}" if verdict == "FAIL" else f"{note} (known bug fixed?)"
        )
    return verdict, note.strip(" ;")


def run_case(case: Case, variant: Variant, scene: Scene, truth: np.ndarray) -> Row:
    """Shade ``scene`` with ``variant`` and judge it against ``truth``."""
    base = dict(
        case=case.name,
        group=case.group,
        summary=case.summary,
        variant=variant.label,
        method=variant.method,
        precision=variant.precision,
        tolerance=variant.tolerance,
    )
    limit = scene.limits.get(variant.precision)
    bug = known_bug(case, variant.label)
    rules = refusals.expected(scene, variant.label)
    t0 = time.perf_counter()
    stats: dict = {}
    with warnings.catch_warnings(record=True) as caught, patched(scene.patch):
        warnings.simplefilter("always")
        try:
            out = shading.shade(
                scene.gbuffer,
                scene.lights,
                scene.materials,
                method=variant.method,
                precision=variant.precision,
                stats=stats,
                **variant.options,
                **scene.options,
            )
        except Exception as exc:  # a refusal is judged against the rules; a crash is a FAIL
            rule = refusals.accepted(exc, rules)
            if rule is not None:
                note = f"{exc} [expected: {rule.name}: {rule.why}]"
                verdict, note = with_known_bug("refused", note, bug)
            else:
                kind = "unexpected refusal" if isinstance(exc, ValueError) else "crash"
                verdict, note = with_known_bug("FAIL", f"{kind}: {type(exc).__name__}: {exc}", bug)
            return Row(**base, max_rel_error=None, nonfinite=0, verdict=verdict, note=note)
    seconds = time.perf_counter() - t0
    msgs = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    nonfinite = int(np.count_nonzero(~np.isfinite(out)))
    with np.errstate(invalid="ignore", over="ignore"):
        same = out.shape == truth.shape
        err = max_rel_error(out, truth) if same else float("inf")
        abs_err = float(np.max(np.abs(out.astype(np.float64) - truth))) if same else np.inf
    tol = variant.tolerance
    verdict, note, bound = judge(err, nonfinite, tol, limit, None, abs_err)
    error_bound, violated, finding = check_error_bound(stats, out, truth, variant.precision, limit)
    if violated:
        verdict, note = "FAIL", f"{note}; error exceeds the stated error_bound {error_bound:.3g}"
    if rules:
        names = ", ".join(r.name for r, _ in rules)
        verdict, note = "FAIL", f"{note}; expected a refusal ({names}) but it returned an image"
    verdict, note = with_known_bug(verdict, note, bug)
    err_value = float(err) if np.isfinite(err) else None
    return Row(
        **base,
        max_rel_error=err_value,
        nonfinite=nonfinite,
        verdict=verdict,
        bound=bound,
        note=note,
        error_bound=error_bound,
        finding=finding,
        warnings=msgs,
        seconds=seconds,
    )


def run_suite(
    *,
    quick: bool = False,
    cases: Iterable[str] | None = None,
    methods: Iterable[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Run ``cases`` (default: all of :data:`~.cases.CASES`) against ``methods``.

    Returns
    -------
    dict
        ``rows`` (list of :class:`Row` dicts), ``variants``, ``cases`` (name → truth
        note), ``tolerance``, ``floor``, ``quick``, ``device`` and ``seconds``.
    """
    from ..device.runtime import get_context

    device = get_context().describe()  # no device: fail now, with the install hint
    chosen = CASES if cases is None else [c for c in CASES if c.name in set(cases)]
    if cases is not None:
        unknown = sorted(set(cases) - {c.name for c in chosen})
        if unknown:
            valid = ", ".join(c.name for c in CASES)
            raise ValueError(f"unknown stability case(s) {unknown}; expected one of {valid}")
    cols = variants(methods)
    rows, notes, t0 = [], {}, time.perf_counter()
    for case in chosen:
        scene = case.build(quick)
        truth, notes[case.name] = truth_of(scene)
        for v in cols:
            row = run_case(case, v, scene, truth)
            rows.append(row.to_dict())
            if log is not None:
                err = "-" if row.max_rel_error is None else f"{row.max_rel_error:.2e}"
                log(f"{case.name:26s} {v.label:18s} {err:>9s} {row.verdict}")
    return {
        "rows": rows,
        "variants": [asdict(v) for v in cols],
        "cases": notes,
        "tolerance": TOLERANCE,
        "floor": REL_FLOOR,
        "quick": quick,
        "device": device,
        "seconds": time.perf_counter() - t0,
    }
