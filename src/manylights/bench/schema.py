"""The documented schema of ``results.json`` and a small checker (a JSON-Schema subset).

:data:`SCHEMA` is the reference for the file's layout; :func:`validate` checks a loaded
document against it (keywords: ``type`` (a name or a list of names), ``required``,
``properties``, ``items``, ``enum``, ``minimum``). Numbers that are not finite are written
as ``null`` (the file is strict JSON).
"""

from __future__ import annotations

SCHEMA_VERSION = 1

NUM = ["number"]
NUM_OR_NULL = ["number", "null"]
STR_OR_NULL = ["string", "null"]
STAT = {
    "type": ["object", "null"],
    "required": ["median", "min", "max"],
    "properties": {k: {"type": NUM} for k in ("median", "min", "max")},
}

TIMING = {
    "type": ["object", "null"],
    "required": ["repeats", "first_call_s", "total_s", "kernel_s"],
    "properties": {
        "repeats": {"type": "integer", "minimum": 0},
        "first_call_s": {"type": NUM, "minimum": 0},  # warm-up: builds, JIT compiles
        "build_s": {"type": NUM_OR_NULL},
        "total_s": STAT,  # whole call (pack + upload + kernel + download)
        "kernel_s": STAT,  # the lighting loop alone (queue.finish() around it)
        "upload_s": {"type": NUM_OR_NULL},
        "download_s": {"type": NUM_OR_NULL},
        "setup_s": {"type": NUM_OR_NULL},  # VTK: building actors and lights
        "first_frame_s": {"type": NUM_OR_NULL},  # VTK: includes the shader compile
        "scope": {"enum": ["full", "subset"]},  # subset: the reference on sampled pixels
        "pixels_timed": {"type": "integer"},
        "note": {"type": "string"},
    },
}

ACCURACY = {
    "type": ["object", "null"],
    "required": [
        "mode",
        "pixels",
        "rel_rmse",
        "rel_rmse_ci95",
        "max_rel_error",
        "frac_above_1pct",
        "frac_above_2pct",
        "psnr_db",
        "nan_count",
        "inf_count",
        "comparable",
    ],
    "properties": {
        "mode": {"enum": ["full", "subset"]},
        "pixels": {"type": "integer", "minimum": 0},
        "rel_rmse": {"type": NUM, "minimum": 0},
        "rel_rmse_ci95": {"type": "array", "items": {"type": NUM}},
        "max_rel_error": {"type": NUM_OR_NULL},
        "frac_above_1pct": {"type": NUM, "minimum": 0},
        "frac_above_2pct": {"type": NUM, "minimum": 0},
        "psnr_db": {"type": NUM_OR_NULL},  # null: identical images
        "nan_count": {"type": "integer", "minimum": 0},
        "inf_count": {"type": "integer", "minimum": 0},
        "comparable": {"type": "boolean"},  # false: a different model (VTK)
        "note": {"type": "string"},
    },
}

RUN = {
    "type": "object",
    "required": [
        "id",
        "impl",
        "method",
        "label",
        "scene",
        "placement",
        "width",
        "height",
        "n_lights",
        "n_foreground",
        "status",
        "reason",
        "timing",
        "accuracy",
    ],
    "properties": {
        "id": {"type": "string"},
        "key": {"type": "string"},
        "impl": {"enum": ["manylights", "reference", "numba", "c-omp", "vtk"]},
        "method": {"type": "string"},
        "label": {"type": "string"},
        "precision": {"type": STR_OR_NULL},
        "specialize": {"type": ["boolean", "null"]},
        "setting": {"type": "object"},
        "exact": {"type": "boolean"},
        "scene": {"type": "string"},
        "placement": {"type": "string"},
        "width": {"type": "integer", "minimum": 1},
        "height": {"type": "integer", "minimum": 1},
        "n_lights": {"type": "integer", "minimum": 1},
        "n_foreground": {"type": "integer", "minimum": 0},
        "status": {"enum": ["ok", "skipped", "failed"]},
        "reason": {"type": STR_OR_NULL},
        "kernel": {"type": STR_OR_NULL},
        "timing": TIMING,
        "pixel_lights_per_s": {"type": NUM_OR_NULL},  # foreground pixels × lights / kernel
        "flops_per_eval": {"type": NUM_OR_NULL},
        "gflops": {"type": NUM_OR_NULL},
        "fraction_of_peak": {"type": NUM_OR_NULL},
        "speedup_vs_brute": {"type": NUM_OR_NULL},  # brute float32 specialized total / this
        "speedup_predicted": {"type": "boolean"},  # brute force's time was predicted, not run
        "predicted_s": {"type": NUM_OR_NULL},  # skipped as over budget: one call predicted
        "accuracy": ACCURACY,
        "model_check": {"type": ["object", "null"]},  # VTK only
        "method_stats": {"type": "object"},  # approximate methods: their shade() stats
    },
}

SCHEMA = {
    "type": "object",
    "required": [
        "schema_version",
        "complete",
        "created",
        "command",
        "config",
        "machine",
        "device",
        "versions",
        "flops",
        "scenes",
        "runs",
        "notes",
    ],
    "properties": {
        "schema_version": {"enum": [SCHEMA_VERSION]},
        "complete": {"type": "boolean"},  # false: interrupted (Ctrl-C) or checkpoint
        "created": {"type": "string"},
        "elapsed_s": {"type": NUM},
        "command": {"type": "array", "items": {"type": "string"}},
        "config": {
            "type": "object",
            "required": ["lights", "resolutions", "scenes", "seed", "budget_s", "methods"],
        },
        "machine": {"type": "object", "required": ["cpu_count", "platform"]},
        "device": {
            "type": "object",
            "required": ["description", "float32_gflops"],
            "properties": {
                "description": {"type": "string"},
                "float32_gflops": {"type": NUM_OR_NULL},
                "float64_gflops": {"type": NUM_OR_NULL},
            },
        },
        "versions": {"type": "object", "required": ["manylights", "numpy", "pyopencl"]},
        "flops": {"type": "object"},
        "scenes": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["scene", "width", "height", "n_foreground", "raster_s"],
                "properties": {"raster_s": {"type": NUM, "minimum": 0}},
            },
        },
        "runs": {"type": "array", "items": RUN},
        "left_out": {"type": "array", "items": {"type": "object", "required": ["name", "reason"]}},
        "notes": {"type": "array", "items": {"type": "string"}},
    },
}

_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "null": lambda v: v is None,
}


def validate(doc: object, schema: dict = SCHEMA, path: str = "$") -> list[str]:
    """Errors of ``doc`` against ``schema`` (empty if it conforms), each naming its path.

    Examples
    --------
    >>> validate({"a": 1}, {"type": "object", "required": ["a", "b"]})
    ['$: missing key b']
    """
    errors: list[str] = []
    types = schema.get("type")
    if types is not None:
        names = [types] if isinstance(types, str) else types
        if not any(_TYPES[t](doc) for t in names):
            return [f"{path}: expected {'/'.join(names)}, got {type(doc).__name__}"]
    if "enum" in schema and doc not in schema["enum"]:
        errors.append(f"{path}: {doc!r} not in {schema['enum']}")
    if "minimum" in schema and _TYPES["number"](doc) and doc < schema["minimum"]:
        errors.append(f"{path}: {doc} < minimum {schema['minimum']}")
    if isinstance(doc, dict):
        errors += [f"{path}: missing key {k}" for k in schema.get("required", ()) if k not in doc]
        for key, sub in schema.get("properties", {}).items():
            if key in doc:
                errors += validate(doc[key], sub, f"{path}.{key}")
    if isinstance(doc, list) and "items" in schema:
        for i, item in enumerate(doc):
            errors += validate(item, schema["items"], f"{path}[{i}]")
    return errors
