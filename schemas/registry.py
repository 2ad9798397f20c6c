"""The streams of the pipeline: which model travels where, who produces it, how often."""

from dataclasses import dataclass

from pydantic import BaseModel

from giveway.schemas import v1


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

STREAMS: dict[str, Stream] = {
    s.path: s
    for s in (
        Stream("map/lanes", v1.MapLanes, 1, 0, True, "map", "latched, on load", 256 * _MiB),
        Stream("map/stop_lines", v1.StopLines, 1, 0, True, "map", "latched, on load", 16 * _MiB),
        Stream("ego/state", v1.EgoState, 1, 0, False, "sim_bridge", "10 Hz", 64 * 1024),
        Stream("ego/route", v1.EgoRoute, 1, 0, True, "sim_bridge", "latched, on change", 16 * _MiB),
        Stream("perception/objects", v1.ObjectList, 1, 0, False, "sim_bridge", "10 Hz", 8 * _MiB),
        Stream("prediction/objects", v1.PredictedObjects, 1, 0, False, "prediction", "per ObjectList", 64 * _MiB),
        Stream("decision/yield", v1.YieldDecision, 1, 0, False, "yield_decider", "per PredictedObjects", 8 * _MiB),
        Stream("behavior/state", v1.BehaviorState, 1, 0, False, "fsm", "10 Hz", 64 * 1024),
        Stream("diagnostics", v1.Diagnostics, 1, 0, False, "every service", "1 Hz", 4 * _MiB),
    )
}

# Request/reply models of queryables, keyed by query path.
QUERIES: dict[str, tuple[type[BaseModel], type[BaseModel]]] = {
    "map/route": (v1.RouteRequest, v1.EgoRoute),
    "map/nearest_lane": (v1.NearestLaneRequest, v1.NearestLaneReply),
}

# Every model that may appear in an envelope, by schema name.
MODELS: dict[str, tuple[type[BaseModel], int, int]] = {
    **{s.schema: (s.model, s.major, s.minor) for s in STREAMS.values()},
    **{m.__name__: (m, 1, 0) for pair in QUERIES.values() for m in pair},
}


def stream_for_model(model: type[BaseModel]) -> Stream:
    for stream in STREAMS.values():
        if stream.model is model:
            return stream
    raise KeyError(f"{model.__name__} is not the model of any stream")
