"""Rebuilding a ``Run`` from its archived messages: what every reader and ``check`` decode runs with."""

from __future__ import annotations

import json
from collections.abc import Iterable
from types import SimpleNamespace
from typing import Any

import numpy as np

from . import schema as S
from .codec import SAMPLES_TAG, CodecError, decode, decode_array, decode_dataclass
from .errors import ArchiveError
from .foxglove_view import is_view_topic

__all__ = ["RunBuilder", "message_body", "decode_messages"]


class RunBuilder:
    """Collects one run's messages and rebuilds the ``Run`` when its end marker arrives."""

    def __init__(self, path: str, run_id: str, run_index: int) -> None:
        self.path = path
        self.run_id = run_id
        self.run_index = run_index
        self.msgs: dict[str, list[dict[str, Any]]] = {t: [] for t in S.TOPICS}

    def add(self, topic: str, body: dict[str, Any]) -> None:
        if topic not in self.msgs:  # a flight (uavlog.flight_campaign reads those)
            raise self._fail(f"a {topic} message: this run is a flight into unknown terrain, not a plan run "
                             "(read it with uavlog.flight_campaign.read_flight_runs)")
        self.msgs[topic].append(body)

    def describe(self) -> str:
        have = [f"{len(v)} {t}" for t, v in self.msgs.items() if v]
        return ", ".join(have) if have else "nothing"

    def _fail(self, what: str) -> ArchiveError:
        return ArchiveError(f"{self.path}: run {self.run_id} (index {self.run_index}): {what}")

    def _one(self, topic: str) -> dict[str, Any]:
        m = self.msgs[topic]
        if len(m) != 1:
            raise self._fail(f"expected one {topic} message, found {len(m)}")
        return m[0]

    def build(self) -> Any:
        return self._guard(self._build, "cannot rebuild the run")

    def facts_view(self) -> Any:
        """What :func:`uavlog.summaries.run_facts` reads of the run, decoded from its messages without
        rebuilding it (no ``Trajectory``, no verdict arrays, no trace): ``check`` cross-checks each stored
        summary against it, in a fraction of a full decode. ArchiveError if the messages lack a part."""
        return self._guard(self._facts_view, "cannot read the run's summary figures")

    def _guard(self, make: Any, what: str) -> Any:
        try:
            return make()
        except CodecError as exc:
            raise self._fail(str(exc)) from None
        except ArchiveError:
            raise
        except Exception as exc:  # a record class refused the decoded values, or a part is missing
            raise self._fail(f"{what}: {type(exc).__name__}: {exc}") from None

    def _sample_sets(self) -> tuple[dict[int, dict[str, Any]], list[int | None]]:
        """The run's sample sets (format 6) by number, as array objects, and the set each ``/verdict`` message's
        points refer to (in message order; ``None``: its points are an array), after checking that the sets are
        numbered 0, 1, ... in order, that each is an m x 2 float64 array, and that every verdict whose points
        refer to one names a set of this run with as many points as the verdict classifies: ArchiveError
        otherwise, never a run with wrong points."""
        sets: dict[int, dict[str, Any]] = {}
        for m in self.msgs[S.TOPIC_SAMPLES]:
            k, pts = m.get("set"), m.get("points")
            if k != len(sets) or type(k) is not int:
                raise self._fail(f"a /samples message numbered {k!r}, expected set {len(sets)}")
            if not isinstance(pts, dict) or pts.get("dtype") != "float64" or not isinstance(pts.get("shape"), list) \
                    or len(pts["shape"]) != 2 or pts["shape"][1] != 2:
                raise self._fail(f"/samples set {k} is not an m x 2 float64 array: {str(pts)[:80]}")
            sets[k] = pts
        return sets, [self._samples_ref(m, sets) for m in self.msgs[S.TOPIC_VERDICT]]

    def _samples_ref(self, m: dict[str, Any], sets: dict[int, dict[str, Any]]) -> int | None:
        """The sample set a verdict message's points refer to (checked, see :meth:`_sample_sets`), or ``None``
        when its points are an array."""
        f = m["verdict"]["fields"]
        what = f"the {m.get('validator')}/{'safety' if m.get('safety') else 'no_safety'} verdict of approach " \
               f"{m.get('index')} ({m.get('approach')})"
        for name, v in f.items():
            if name != "points" and isinstance(v, dict) and SAMPLES_TAG in v:
                raise self._fail(f"{what} has a {SAMPLES_TAG} reference in its {name} field, where none may be: "
                                 "only a verdict's points refer to one of its run's sample sets")
        ref = f.get("points")
        if not (isinstance(ref, dict) and SAMPLES_TAG in ref):
            return None
        k = ref[SAMPLES_TAG]
        if len(ref) != 1 or type(k) is not int or k not in sets:
            raise self._fail(f"{what} refers to sample set {k!r}, which the run does not have "
                             f"(it has {len(sets)} /samples set(s))")
        pc = f.get("point_classes")
        n = pc["shape"][0] if isinstance(pc, dict) and isinstance(pc.get("shape"), list) and pc["shape"] else None
        if n != sets[k]["shape"][0]:
            raise self._fail(f"{what} refers to sample set {k} of {sets[k]['shape'][0]} points, but classifies "
                             f"{n} point(s): a mismatched reference")
        return k

    def _facts_view(self) -> Any:
        ns = SimpleNamespace
        self._sample_sets()  # check: every sample reference resolves (the view itself needs no points)
        cfg = self._one(S.TOPIC_CONFIG)
        env_b = self._one(S.TOPIC_ENVIRONMENT)
        sr = self._one(S.TOPIC_SEARCH_RESULT)
        elevation = decode_array(env_b["elevation"])
        env = ns(elevation=elevation, shape=elevation.shape, altitude=decode(env_b["altitude"]),
                 buffer=decode(env_b["buffer"]))
        search = ns(found=decode(sr["found"]), expanded=decode(sr["expanded"]), length=decode(sr["length"]))
        trajs = {m["index"]: m for m in self.msgs[S.TOPIC_TRAJECTORY]}
        mets = {m["index"]: m["metrics"]["fields"] for m in self.msgs[S.TOPIC_METRICS]}
        verdicts: dict[int, dict[tuple[str, bool], Any]] = {}
        for m in self.msgs[S.TOPIC_VERDICT]:
            f = m["verdict"]["fields"]
            verdicts.setdefault(m["index"], {})[(m["validator"], m["safety"])] = ns(ok=decode(f["ok"]),
                                                                                   clearance=decode(f["clearance"]))
        approaches = []
        for i, _ in enumerate(cfg["approaches"]):
            t, m = trajs[i], mets[i]
            tf = t["trajectory"]["fields"]
            approaches.append(ns(
                trajectory=ns(label=t["approach"], iterations=decode(tf["iterations"]), converged=decode(tf["converged"])),
                metrics=ns(**{k: decode(m[k]) for k in ("length", "max_curvature", "total_heading_change",
                                                        "max_deviation")}),
                verdicts=verdicts.get(i, {})))
        return ns(run_id=cfg["run_id"], config=decode(cfg["config"]), env=env, start=decode(cfg["start"]),
                  goal=decode(cfg["goal"]), algorithm=cfg["algorithm"], risk=cfg["risk"], search=search,
                  approaches=tuple(approaches))

    def _build(self) -> Any:
        # planners (and numba with it) only when a run is rebuilt: summary readers never pay for it
        from planners.grid import Environment
        from planners.run import ApproachRecord, Run
        from planners.search_result import SearchResult
        from planners.trace import SearchTrace

        end = self._one(S.TOPIC_END)
        counts = end.get("counts", {})
        for topic in S.TOPICS:
            if topic == S.TOPIC_END:
                continue
            if len(self.msgs[topic]) != counts.get(topic, 0):
                raise self._fail(f"end marker lists {counts.get(topic, 0)} {topic} message(s), found {len(self.msgs[topic])}")
        cfg = self._one(S.TOPIC_CONFIG)
        env_b = self._one(S.TOPIC_ENVIRONMENT)
        sr_b = self._one(S.TOPIC_SEARCH_RESULT)
        tim = self._one(S.TOPIC_TIMING)

        env = Environment(**{k: decode(v) for k, v in env_b.items() if k != "run_id"})
        trace = None
        if sr_b.get("has_trace"):
            parts = sorted(self.msgs[S.TOPIC_SEARCH_TRACE], key=lambda m: m["part"])
            if not parts:
                raise self._fail("the search result has a trace but no /search/trace message arrived")
            expect = 0
            cols: dict[str, list[Any]] = {}
            for i, p in enumerate(parts):
                if p["part"] != i or p["first_event"] != expect:
                    raise self._fail(f"trace part {p['part']} starts at event {p['first_event']}, expected part {i} at {expect}")
                expect += p["n_events"]
                for name, arr in p["columns"].items():
                    cols.setdefault(name, []).append(decode_array(arr))
            merged = {}
            for k, v in cols.items():
                m = v[0] if len(v) == 1 else np.concatenate(v)
                m.setflags(write=False)
                merged[k] = m
            trace = SearchTrace(**merged)
        sr_fields = {k: decode(v) for k, v in sr_b.items() if k not in ("run_id", "has_trace")}
        search = SearchResult(**sr_fields, runtime_s=decode(tim["search_runtime_s"]), trace=trace)

        names = cfg["approaches"]
        trajs = {m["index"]: m for m in self.msgs[S.TOPIC_TRAJECTORY]}
        mets = {m["index"]: m for m in self.msgs[S.TOPIC_METRICS]}
        sets, refs = self._sample_sets()
        samples = {k: decode_array(v) for k, v in sets.items()}
        verdicts: dict[int, dict[tuple[str, bool], Any]] = {}
        for m, k in zip(self.msgs[S.TOPIC_VERDICT], refs):
            v = decode(m["verdict"]) if k is None else decode_dataclass(m["verdict"], {"points": samples[k]})
            verdicts.setdefault(m["index"], {})[(m["validator"], m["safety"])] = v
        approaches = []
        for i, name in enumerate(names):
            if i not in trajs or i not in mets:
                raise self._fail(f"approach {i} ({name}) lacks its trajectory or metrics")
            t = trajs[i]
            extra = {k: decode(v) for k, v in t.get("extra", {}).items()}
            approaches.append(ApproachRecord(decode(t["trajectory"]), decode(mets[i]["metrics"]),
                                             verdicts.get(i, {}), **extra))
        extra = {k: decode(v) for k, v in cfg.get("extra", {}).items()}
        return Run(
            run_id=cfg["run_id"],
            env=env,
            start=decode(cfg["start"]),
            goal=decode(cfg["goal"]),
            algorithm=cfg["algorithm"],
            weights=decode(cfg["weights"]),
            risk=cfg["risk"],
            search=search,
            approaches=tuple(approaches),
            versions=decode(cfg["versions"]),
            config=decode(cfg["config"]),
            timing=decode(tim["timing"]),
            **extra,
        )


def message_body(path: str, run_id: str, topic: str, offset: int, data: bytes) -> dict[str, Any]:
    """A message's JSON object (ArchiveError naming the run and chunk if it is not one)."""
    try:
        body = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArchiveError(f"{path}: run {run_id}: corrupt {topic} message (chunk at byte {offset}): "
                           f"{exc}") from None
    if not isinstance(body, dict):
        raise ArchiveError(f"{path}: run {run_id}: a {topic} message that is not a JSON object "
                           f"(chunk at byte {offset})")
    return body


def decode_messages(path: str, run_id: str, run_index: int, messages: Iterable[tuple[str, bytes]]) -> Any:
    """The ``Run`` of one run's archived ``(topic, payload)`` messages (the view layer skipped); ArchiveError if
    they do not make one."""
    b = RunBuilder(path, run_id, run_index)
    for topic, data in messages:
        if not is_view_topic(topic):
            b.add(topic, message_body(path, run_id, topic, 0, data))
    return b.build()
