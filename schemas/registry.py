"""The streams of the pipeline: which model travels where, who produces it, how often.

A stream path may be registered at several major versions (each on its own key,
``.../@v<major>``): ``STREAM_VERSIONS`` holds them all, ``STREAMS`` the one the
pipeline uses, the newest. An older version stays registered as long as its
consumers or producers may still be out there, so they keep validating.
"""

from dataclasses import dataclass

from pydantic import BaseModel

from giveway.schemas import v1, v2, v3


@dataclass(frozen=True)
class Stream:
    path: str  # key-expression chunks after the vehicle id, before the version chunk
    model: type[BaseModel]
    major: int
    minor: int
    latched: bool  # late joiners get the last sample (maps, route)
    producer: str
    rate: str
    max_bytes: int

    @property
    def schema(self) -> str:
        return self.model.__name__


_MiB = 1 << 20

_REGISTERED = (
    Stream("map/lanes", v1.MapLanes, 1, 0, True, "map", "latched, on load", 256 * _MiB),
    Stream("map/stop_lines", v1.StopLines, 1, 1, True, "map", "latched, on load", 16 * _MiB),
    Stream("ego/state", v1.EgoState, 1, 0, False, "sim_bridge", "10 Hz", 64 * 1024),
    Stream("ego/route", v1.EgoRoute, 1, 0, True, "sim_bridge", "latched, on change", 16 * _MiB),
    Stream("perception/objects", v1.ObjectList, 1, 1, False, "sim_bridge", "10 Hz", 8 * _MiB),
    Stream("prediction/objects", v1.PredictedObjects, 1, 1, False, "prediction", "per ObjectList, optional", 64 * _MiB),
    Stream("prediction/objects", v2.PredictedObjects, 2, 2, False, "prediction", "per ObjectList, optional", 64 * _MiB),
    Stream("prediction/objects", v3.PredictedObjects, 3, 0, False, "prediction", "per ObjectList", 64 * _MiB),
    Stream("decision/yield", v1.YieldDecision, 1, 2, False, "yield_decider", "per PredictedObjects", 8 * _MiB),
    Stream("behavior/state", v1.BehaviorState, 1, 0, False, "fsm", "10 Hz", 64 * 1024),
    Stream("diagnostics", v1.Diagnostics, 1, 0, False, "every service", "1 Hz", 4 * _MiB),
)

STREAM_VERSIONS: dict[str, dict[int, Stream]] = {
    path: {s.major: s for s in _REGISTERED if s.path == path} for path in dict.fromkeys(s.path for s in _REGISTERED)
}

STREAMS: dict[str, Stream] = {path: by_major[max(by_major)] for path, by_major in STREAM_VERSIONS.items()}

# Every major version some stream is registered at (recorders and access control cover them all).
MAJORS: tuple[int, ...] = tuple(sorted({s.major for s in _REGISTERED}))


def stream_version(path: str, major: int | None = None) -> Stream:
    """The stream ``path`` at ``major``, or at the version the pipeline uses."""
    if major is None:
        return STREAMS[path]
    versions = STREAM_VERSIONS[path]
    if major not in versions:
        raise KeyError(f"{path} has no major version {major}; registered: {sorted(versions)}")
    return versions[major]


# Request/reply models of queryables, keyed by query path.
QUERIES: dict[str, tuple[type[BaseModel], type[BaseModel]]] = {
    "map/route": (v1.RouteRequest, v1.EgoRoute),
    "map/nearest_lane": (v1.NearestLaneRequest, v1.NearestLaneReply),
}

# Every model that may appear in an envelope, by (schema name, major version): model, minor.
VERSIONS: dict[tuple[str, int], tuple[type[BaseModel], int]] = {
    **{(s.schema, s.major): (s.model, s.minor) for s in _REGISTERED},
    **{(m.__name__, 1): (m, 0) for pair in QUERIES.values() for m in pair},
}

# The version of each schema the pipeline uses, by schema name: model, major, minor.
MODELS: dict[str, tuple[type[BaseModel], int, int]] = {
    **{s.schema: (s.model, s.major, s.minor) for s in STREAMS.values()},
    **{m.__name__: (m, 1, 0) for pair in QUERIES.values() for m in pair},
}

_BY_MODEL: dict[type[BaseModel], tuple[str, int, int]] = {
    model: (name, major, minor) for (name, major), (model, minor) in VERSIONS.items()
}


def schema_of(model: type[BaseModel]) -> tuple[str, int, int]:
    """(schema name, major, minor) of a registered model, whichever version it is."""
    if model not in _BY_MODEL:
        raise KeyError(f"{model.__name__} ({model.__module__}) is not a registered schema")
    return _BY_MODEL[model]


def stream_for_model(model: type[BaseModel]) -> Stream:
    for stream in _REGISTERED:
        if stream.model is model:
            return stream
    raise KeyError(f"{model.__name__} is not the model of any stream")
