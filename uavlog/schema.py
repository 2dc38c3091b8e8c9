"""The one place that names what uavplan records: Rerun entities, timelines, MCAP topics, schemas, colours.

Both sinks (:mod:`uavlog.rerun_log` and :mod:`uavlog.archive`) import their names from
here; ``docs/recording.md`` documents them. Changing a name or a message layout is a
format change: bump :data:`FORMAT_VERSION` and the affected schema's version.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "FORMAT_VERSION", "APPLICATION_ID", "TIMELINE_STEP", "STEP_NS", "RUN_NS", "CLOCK_EPOCH_NS", "Clock", "CLOCK",
    "LEGACY_CLOCK", "clock_of", "clock_ns", "CELL_CENTRE_OFFSET",
    "ENTITY", "ACCUMULATING_ENTITIES", "APPROACH_PARTS", "approach_entity", "verdict_entity", "contacts_entity",
    "failures_entity",
    "CLASS_COLORS", "POINT_CLASS_COLORS", "OVERLAY_COLORS",
    "TOPICS", "TOPIC_CONFIG", "TOPIC_ENVIRONMENT", "TOPIC_SEARCH_RESULT", "TOPIC_SEARCH_TRACE", "TOPIC_TRAJECTORY",
    "TOPIC_METRICS", "TOPIC_VERDICT", "TOPIC_TIMING", "TOPIC_END", "TOPIC_SAMPLES",
    "SCHEMA_PREFIX", "SCHEMAS", "FLIGHT_TOPICS", "FLIGHT_SCHEMAS", "ALL_SCHEMAS", "schema_name", "parse_schema_name", "json_schema",
    "MESSAGE_ENCODING", "SCHEMA_ENCODING", "METADATA_RUN", "METADATA_CAMPAIGN", "TRACE_EVENTS_PER_MESSAGE",
]

#: Version of the whole recording layout (entity tree + archive). Readers refuse newer ones.
FORMAT_VERSION = 6
APPLICATION_ID = "uavplan"

# --------------------------------------------------------------------------- time
#: The one timeline both sinks share: a sequence. Step 0 is the search's initialisation,
#: step k its k-th expansion; the smoothing approaches (and each adaptive iteration)
#: follow on the next steps (see :func:`uavlog.steps.step_layout`).
TIMELINE_STEP = "step"
#: MCAP clock (format 3 on): ``log_time = publish_time = CLOCK_EPOCH_NS + run_index * RUN_NS + step * STEP_NS``.
#: Deterministic (nothing comes from the wall clock) and readable in Rerun and Foxglove: run
#: 0 starts at 2021-01-01T00:00:00Z (the paper's year), each run of an archive owns one hour
#: (run k starts at k:00), and one step is one millisecond (step 242 is at 0.242 s), so a run
#: may have up to 3.6 × 10⁶ steps and runs never overlap in time.
CLOCK_EPOCH_NS = 1_609_459_200_000_000_000
STEP_NS = 1_000_000
RUN_NS = 3_600_000_000_000


@dataclass(frozen=True)
class Clock:
    """An archive format's clock: where run ``k``'s step ``s`` sits on MCAP's nanosecond time line."""

    epoch_ns: int
    run_ns: int
    step_ns: int

    def ns(self, run_index: int, step: int) -> int:
        return self.epoch_ns + int(run_index) * self.run_ns + int(step) * self.step_ns

    def position(self, t_ns: int) -> tuple[int, int]:
        """``(run_index, step)`` of a timestamp (the index is negative before the epoch)."""
        idx, rem = divmod(int(t_ns) - self.epoch_ns, self.run_ns)
        return idx, rem // self.step_ns

    def window(self, run_index: int) -> tuple[int, int]:
        """``[lo, hi)``: the log times of run ``run_index``."""
        lo = self.ns(run_index, 0)
        return lo, lo + self.run_ns


#: The clock archives of this format are written with.
CLOCK = Clock(CLOCK_EPOCH_NS, RUN_NS, STEP_NS)
#: Formats 1 and 2: ``run_index · 10¹² + step · 10³`` ns from 1970 (1 µs per step, 1000 s per run).
LEGACY_CLOCK = Clock(0, 1_000_000_000_000, 1_000)


def clock_of(version: int | None) -> Clock:
    """The clock of an archive of format ``version`` (``None``: another writer's file, read with today's)."""
    return LEGACY_CLOCK if version is not None and version <= 3 else CLOCK


def clock_ns(run_index: int, step: int) -> int:
    """The deterministic MCAP timestamp of ``step`` of the ``run_index``-th run of an archive written today."""
    return CLOCK.ns(run_index, step)


# --------------------------------------------------------------------------- Rerun
#: Cell ``(x, y)`` is drawn as the image pixel spanning ``[x, x+1) × [y, y+1)``, so every
#: point, line and curve is logged at ``(x + 0.5, y + 0.5)``: a cell centre lands on the
#: pixel centre.
CELL_CENTRE_OFFSET = 0.5

#: Rerun entity paths. Everything spatial lives under ``map`` (one 2-D space, image
#: pixel coordinates); ``plots`` holds time series and ``events`` the text log.
ENTITY: dict[str, str] = {
    "map": "map",  # AnnotationContext of the cell classes (static)
    "classes": "map/classes",  # SegmentationImage of env.classes (static)
    "elevation": "map/elevation",  # DepthImage of env.elevation, 0..100 (static)
    "start": "map/start",  # Points2D (static)
    "goal": "map/goal",  # Points2D (static)
    "open": "map/search/open",  # Points2D: the whole open list after each step (one row per step)
    "closed": "map/search/closed",  # Points2D: the cell closed at each step (accumulate to the cursor)
    "expanded": "map/search/expanded",  # Points2D: the node expanded at this step (empty at other steps)
    "tree_closed": "map/search/tree/closed",  # LineStrips2D: closed node -> parent, one row per expansion (accumulate)
    "tree_open": "map/search/tree/open",  # LineStrips2D: open node -> current parent, after each step
    "parent_changes": "map/search/parent_changes",  # LineStrips2D: parent links set at this step
    "los_pass": "map/search/los/pass",  # LineStrips2D: line-of-sight checks of this step that passed
    "los_fail": "map/search/los/fail",  # LineStrips2D: ... that failed
    "path": "map/path",  # LineStrips2D: the grid path (at the search's last step)
    "waypoints": "map/path/waypoints",  # Points2D
    "veil": "map/veil",  # SegmentationImage of env.classes, translucent, over the search from the first smoothing step
    "smoothing": "map/smoothing",  # approach subtrees, see approach_entity()
    "legend_swatches": "map/legend/swatches",  # LineStrips2D (static): one colour swatch per approach, right of the map
    "legend_names": "map/legend/names",  # Points2D: the approaches' names under their swatches (▶ being built, ✗ failed)
    "plots": "plots",
    "open_size": "plots/open_size",  # Scalars per step
    "closed_size": "plots/closed_size",  # Scalars per step
    "f_expanded": "plots/f_expanded",  # Scalars per expansion: f of the expanded node
    "events": "events",  # TextLog: search found / failed, approaches, verdicts, disagreements
}

#: Entities whose rows are increments: a view shows them accumulated from the start to the cursor.
ACCUMULATING_ENTITIES = (ENTITY["closed"], ENTITY["tree_closed"])

#: Parts of an approach subtree ``map/smoothing/<approach>/<part>``.
APPROACH_PARTS = ("curve", "control_points", "inserted", "tightened")


def approach_entity(approach: str, part: str) -> str:
    """``map/smoothing/<approach>/<part>``: ``curve`` (LineStrips2D), ``control_points``,
    ``inserted`` and ``tightened`` (Points2D)."""
    return f"{ENTITY['smoothing']}/{approach}/{part}"


def failures_entity(approach: str, validator: str) -> str:
    """``map/smoothing/<approach>/failures/<rounding|exact>``: crosses (LineStrips2D) on the samples the
    rounding validator fails and on the exact validator's contact points, both with the safety feature."""
    return f"{ENTITY['smoothing']}/{approach}/failures/{validator}"


def verdict_entity(approach: str, validator: str, safety: bool) -> str:
    """``map/smoothing/<approach>/samples/<validator>/<safety|no_safety>``: the sample points, coloured by class."""
    return f"{ENTITY['smoothing']}/{approach}/samples/{validator}/{'safety' if safety else 'no_safety'}"


def contacts_entity(approach: str, safety: bool) -> str:
    """``map/smoothing/<approach>/contacts/<safety|no_safety>``: the exact validator's contact points."""
    return f"{ENTITY['smoothing']}/{approach}/contacts/{'safety' if safety else 'no_safety'}"


# --------------------------------------------------------------------------- colours (RGB)
#: The paper's cell class colours (§2.1, Fig. 2), indexed like planners.grid.CLASS_NAMES.
CLASS_COLORS: dict[str, tuple[int, int, int]] = {
    "free": (255, 255, 255),
    "safe": (255, 0, 255),
    "risky": (255, 0, 0),
    "blocked": (0, 0, 0),
    "buffer": (255, 255, 0),
}
#: Sample point colours by validator class (planners.validate.POINT_CLASSES); chosen to
#: stand out from every cell colour above.
POINT_CLASS_COLORS: dict[str, tuple[int, int, int]] = {
    "ok": (0, 170, 0),
    "buffer": (255, 140, 0),
    "blocked": (0, 90, 255),
    "outside": (128, 128, 128),
}
OVERLAY_COLORS: dict[str, tuple[int, int, int]] = {
    "start": (0, 200, 0),
    "goal": (0, 120, 255),
    "open": (0, 190, 255),
    "closed": (150, 150, 150),
    "expanded": (255, 120, 0),
    "tree_closed": (110, 110, 110),
    "tree_open": (0, 150, 220),
    "parent_changes": (255, 120, 0),
    "los_pass": (0, 200, 0),
    "los_fail": (230, 0, 0),
    "path": (0, 60, 200),
    "control_points": (20, 20, 20),  # neutral: never mistaken for an approach's colour
    "inserted": (90, 90, 90),
    "tightened": (255, 120, 0),  # a disc around the corner's control point
    "contacts": (255, 0, 0),
}
# --------------------------------------------------------------------------- MCAP
MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
#: MCAP metadata record names: one ``run`` record per run, written after the run's last
#: chunk (so its presence means the run is whole on disk), and an optional ``campaign``.
METADATA_RUN = "run"
METADATA_CAMPAIGN = "campaign"
#: The search trace is split into messages of at most this many events.
TRACE_EVENTS_PER_MESSAGE = 16384

TOPIC_CONFIG = "/run/config"
TOPIC_ENVIRONMENT = "/run/environment"
TOPIC_SEARCH_RESULT = "/search/result"
TOPIC_SEARCH_TRACE = "/search/trace"
TOPIC_SAMPLES = "/samples"
TOPIC_TRAJECTORY = "/trajectory"
TOPIC_METRICS = "/metrics"
TOPIC_VERDICT = "/verdict"
TOPIC_TIMING = "/run/timing"
TOPIC_END = "/run/end"

#: Topics in the order a run writes them.
TOPICS = (
    TOPIC_CONFIG, TOPIC_ENVIRONMENT, TOPIC_SEARCH_RESULT, TOPIC_SEARCH_TRACE,
    TOPIC_SAMPLES, TOPIC_TRAJECTORY, TOPIC_METRICS, TOPIC_VERDICT, TOPIC_TIMING, TOPIC_END,
)

SCHEMA_PREFIX = "uavplan."
#: topic -> (schema base name, version). The MCAP schema name is ``<base>.v<version>``.
SCHEMAS: dict[str, tuple[str, int]] = {
    TOPIC_CONFIG: ("uavplan.RunConfig", 1),
    TOPIC_ENVIRONMENT: ("uavplan.Environment", 1),
    TOPIC_SEARCH_RESULT: ("uavplan.SearchResult", 1),
    TOPIC_SEARCH_TRACE: ("uavplan.SearchTracePart", 1),
    TOPIC_SAMPLES: ("uavplan.Samples", 1),
    TOPIC_TRAJECTORY: ("uavplan.Trajectory", 2),
    TOPIC_METRICS: ("uavplan.ShapeMetrics", 1),
    TOPIC_VERDICT: ("uavplan.Verdict", 2),
    TOPIC_TIMING: ("uavplan.RunTiming", 1),
    TOPIC_END: ("uavplan.RunEnd", 1),
}

#: The flight topics (:mod:`uavlog.flights`), in the order a flight writes them. In a
#: campaign archive a flight is a run whose messages are these, then ``/run/end``.
TOPIC_FLIGHT, TOPIC_FLIGHT_REPLAN, TOPIC_FLIGHT_END = "/flight/config", "/flight/replan", "/flight/end"
FLIGHT_TOPICS = (TOPIC_FLIGHT, TOPIC_FLIGHT_REPLAN, TOPIC_FLIGHT_END)
FLIGHT_SCHEMAS: dict[str, tuple[str, int]] = {
    TOPIC_FLIGHT: ("uavplan.Flight", 1),
    TOPIC_FLIGHT_REPLAN: ("uavplan.FlightReplan", 1),
    TOPIC_FLIGHT_END: ("uavplan.FlightEnd", 1),
}
#: Every topic an archive may hold, with its schema.
ALL_SCHEMAS: dict[str, tuple[str, int]] = {**SCHEMAS, **FLIGHT_SCHEMAS}


def schema_name(topic: str) -> str:
    """The versioned MCAP schema name of a topic, e.g. ``uavplan.Trajectory.v1``."""
    base, version = ALL_SCHEMAS[topic]
    return f"{base}.v{version}"


def parse_schema_name(name: str) -> tuple[str, int] | None:
    """``("uavplan.Trajectory", 1)`` from ``"uavplan.Trajectory.v1"``; ``None`` if not of that form."""
    base, _, v = name.rpartition(".v")
    if not base or not v.isdigit():
        return None
    return base, int(v)


# ------------------------------------------------------------------ JSON schemas
_DEFS: dict[str, Any] = {
    "ndarray": {
        "description": "A numpy array: dtype name, shape, and the C-order little-endian bytes in base64.",
        "type": "object",
        "properties": {
            "dtype": {"type": "string", "examples": ["float64", "int64", "int32", "uint8", "bool"]},
            "shape": {"type": "array", "items": {"type": "integer", "minimum": 0}},
            "data": {"type": "string", "contentEncoding": "base64"},
        },
        "required": ["dtype", "shape", "data"],
        "additionalProperties": False,
    },
    "float": {
        "description": "A float64: a JSON number (shortest repr, round-trips exactly) or a tagged non-finite value.",
        "oneOf": [
            {"type": "number"},
            {"type": "object", "properties": {"$float": {"type": "string"}}, "required": ["$float"],
             "additionalProperties": False},
        ],
    },
    "arrays": {
        "description": "Format 6: a tuple of numpy arrays of one dtype, packed: the dtype name, each array's "
                       "shape, and the arrays' C-order little-endian bytes one after another, in base64.",
        "type": "object",
        "properties": {"$arrays": {
            "type": "object",
            "properties": {
                "dtype": {"type": "string"},
                "shapes": {"type": "array", "minItems": 1,
                           "items": {"type": "array", "items": {"type": "integer", "minimum": 0}}},
                "data": {"type": "string", "contentEncoding": "base64"},
            },
            "required": ["dtype", "shapes", "data"],
            "additionalProperties": False,
        }},
        "required": ["$arrays"],
        "additionalProperties": False,
    },
    "samples_ref": {
        "description": "Format 6: a verdict's points, given as the number of one of its run's /samples sets "
                       "(the set's points array, bit for bit).",
        "type": "object",
        "properties": {"$samples": {"type": "integer", "minimum": 0}},
        "required": ["$samples"],
        "additionalProperties": False,
    },
    "value": {
        "description": (
            "Any value in uavlog's lossless JSON encoding (uavlog/codec.py): plain JSON, an ndarray "
            "object, or one of the tagged objects $float, $scalar, $tuple, $arrays (format 6), $bytes, "
            "$dict, $dataclass (+ fields), and in a verdict's points $samples (format 6)."
        ),
    },
    "dataclass": {
        "description": "A dataclass instance: its import path and its init fields (each a value).",
        "type": "object",
        "properties": {"$dataclass": {"type": "string"}, "fields": {"type": "object"}},
        "required": ["$dataclass", "fields"],
    },
}

_RUN_ID = {"type": "string", "description": "The run this message belongs to (Run.run_id)."}
_V = {"$ref": "#/$defs/value"}
_A = {"$ref": "#/$defs/ndarray"}
_F = {"$ref": "#/$defs/float"}

_BODIES: dict[str, dict[str, Any]] = {
    TOPIC_CONFIG: {
        "description": "The run's inputs and provenance (Run minus env, search, approaches, timing).",
        "properties": {
            "run_id": _RUN_ID, "start": _V, "goal": _V, "algorithm": {"type": "string"}, "weights": _V,
            "risk": {"type": "string"}, "config": _V, "versions": {"type": "object"},
            "approaches": {"type": "array", "items": {"type": "string"}},
            "extra": {"type": "object", "description": "Run fields this schema version does not name."},
        },
        "required": ["run_id", "start", "goal", "algorithm", "weights", "risk", "config", "versions", "approaches"],
    },
    TOPIC_ENVIRONMENT: {
        "description": "planners.Environment: the elevation raster and how the grid was made.",
        "properties": {"run_id": _RUN_ID, "elevation": _A, "altitude": {"type": "integer"},
                       "buffer": {"type": "integer"}, "source": _V},
        "required": ["run_id", "elevation", "altitude", "buffer", "source"],
    },
    TOPIC_SEARCH_RESULT: {
        "description": "planners.SearchResult without trace (see /search/trace) and runtime_s (see /run/timing).",
        "properties": {"run_id": _RUN_ID, "found": {"type": "boolean"}, "path": _A, "length": _F, "cost": _F,
                       "expanded": {"type": "integer"}, "has_trace": {"type": "boolean"}},
        "required": ["run_id", "found", "path", "has_trace"],
    },
    TOPIC_SEARCH_TRACE: {
        "description": "Events first_event .. first_event+n_events-1 of the columnar search trace; one "
                       "array per SearchTrace column (step, kind, cell, parent, g, f).",
        "properties": {"run_id": _RUN_ID, "part": {"type": "integer"}, "first_event": {"type": "integer"},
                       "n_events": {"type": "integer"}, "columns": {"type": "object", "additionalProperties": _A}},
        "required": ["run_id", "part", "first_event", "n_events", "columns"],
    },
    TOPIC_SAMPLES: {
        "description": "Format 6: one of the run's sample sets, numbered 0, 1, ... in the order they are written: "
                       "the sample points (m x 2 float64) of a distinct curve, stored once for every verdict whose "
                       "points it is (a verdict's points field is then {\"$samples\": set}). Written before the "
                       "/trajectory of the first approach whose verdicts use it, at that approach's final step.",
        "properties": {"run_id": _RUN_ID, "set": {"type": "integer", "minimum": 0}, "points": _A},
        "required": ["run_id", "set", "points"],
    },
    TOPIC_TRAJECTORY: {
        "description": "One approach's planners.Trajectory (approach, path, pieces, fractions, iterations, "
                       "converged, history of AdaptiveStep, driver). v2 (format 3): the (approach, driver) "
                       "pair is first-class; 'approach' is the pair's label (adaptive_corner_exact for "
                       "adaptive_corner driven by the exact validator), 'driver' the driving validator "
                       "(null for a plain approach). v1 had no driver: its approach named the pair.",
        "properties": {"run_id": _RUN_ID, "index": {"type": "integer"}, "approach": {"type": "string"},
                       "driver": {"type": ["string", "null"], "enum": ["rounding", "exact", None]},
                       "trajectory": {"$ref": "#/$defs/dataclass"}, "extra": {"type": "object"}},
        "required": ["run_id", "index", "approach", "driver", "trajectory"],
    },
    TOPIC_METRICS: {
        "description": "One approach's planners.ShapeMetrics.",
        "properties": {"run_id": _RUN_ID, "index": {"type": "integer"}, "approach": {"type": "string"},
                       "metrics": _V},
        "required": ["run_id", "index", "approach", "metrics"],
    },
    TOPIC_VERDICT: {
        "description": "One planners.Verdict of one approach: (validator, safety) in Run's VERDICT_KEYS order. "
                       "v2 (format 6): the verdict dataclass's points field may be a $samples reference to one of "
                       "the run's /samples sets instead of an array.",
        "properties": {"run_id": _RUN_ID, "index": {"type": "integer"}, "approach": {"type": "string"},
                       "validator": {"type": "string", "enum": ["rounding", "exact"]},
                       "safety": {"type": "boolean"},
                       "verdict": {"allOf": [{"$ref": "#/$defs/dataclass"}, {"properties": {"fields": {
                           "properties": {"points": {"oneOf": [_A, {"$ref": "#/$defs/samples_ref"}]}}}}}]}},
        "required": ["run_id", "index", "approach", "validator", "safety", "verdict"],
    },
    TOPIC_TIMING: {
        "description": "The only wall-clock data of a run: SearchResult.runtime_s and Run.timing.",
        "properties": {"run_id": _RUN_ID, "search_runtime_s": _F, "timing": _V},
        "required": ["run_id", "search_runtime_s", "timing"],
    },
    TOPIC_END: {
        "description": "End marker: the run is whole once this arrives; counts lists the messages per topic "
                       "the run wrote before it.",
        "properties": {"run_id": _RUN_ID, "counts": {"type": "object", "additionalProperties": {"type": "integer"}}},
        "required": ["run_id", "counts"],
    },
}


def json_schema(topic: str) -> dict[str, Any]:
    """The JSON schema (draft 2020-12) registered for a topic's channel."""
    if topic in FLIGHT_SCHEMAS:
        return _flight_json_schema(topic)
    base, version = SCHEMAS[topic]
    body = _BODIES[topic]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"urn:uavplan:schema:{base}:v{version}",
        "title": f"{base} v{version}",
        "description": body["description"],
        "type": "object",
        "properties": body["properties"],
        "required": body["required"],
        "$defs": _DEFS,
    }


def _flight_json_schema(topic: str) -> dict[str, Any]:
    base, version = FLIGHT_SCHEMAS[topic]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"{base}.v{version}",
        "description": f"uavplan flight archive, topic {topic}; values encoded by uavlog.codec (docs/unknown.md)",
        "type": "object",
        "required": ["run_id"],
        "properties": {"run_id": {"type": "string"}},
    }
