"""Imperative shell: map and objects in over Zenoh, PredictedObjects out, rejections reported."""

import time

from giveway.runtime import Node, RuntimeConfig
from giveway.runtime.sync import SourceStamps, went_back
from giveway.schemas import Envelope, same_map
from giveway.schemas.v1 import MapLanes, ObjectList, StopLines
from giveway.schemas.v2 import MapRef
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.wire import to_message, to_v1_message, to_v2_message

SERVICE = "prediction"
OBJECTS = "perception/objects"


class PredictionNode:
    def __init__(self, params: PredictionParams, runtime: RuntimeConfig | None = None) -> None:
        self.params = params
        self.node = Node(SERVICE, runtime)
        self.predictor = Predictor(params)
        self._lanes: MapLanes | None = None
        self._stop_lines: StopLines | None = None
        # admission of the source's stamps: restart_confirm of them in order far behind the
        # newest are a source whose time restarted (admitted; the cycle then restarts)
        self._stamps = SourceStamps(
            max_age=params.max_age, restart_gap=params.restart_gap, restart_confirm=params.restart_confirm
        )
        self._stepped_stamp: float | None = None  # the last ObjectList the cycle stepped
        # the map the graph was built on, once it has the lanes and their stop lines: until
        # then the predictions say they were made without a map, and the decider fails safe
        self._map_ref: MapRef | None = None
        self._last_input = time.monotonic()
        self._stale = {"map/lanes"}
        self.node.diagnostics.set_stale(self._stale)
        self._pub = self.node.publisher("prediction/objects")
        # v1 and v2 beside v3 only for consumers not yet on v3: building them costs more than v3
        self._pub_v1 = self.node.publisher("prediction/objects", major=1) if params.publish_v1 else None
        self._pub_v2 = self.node.publisher("prediction/objects", major=2) if params.publish_v2 else None
        self.node.subscribe("map/lanes", self._on_lanes)
        self.node.subscribe("map/stop_lines", self._on_stop_lines)
        # Stamps are checked in arrival order; the prediction itself always takes the
        # newest admitted ObjectList, so a slow cycle never makes later answers older.
        self.node.subscribe(OBJECTS, self._on_objects, latest_only=True, admit=self._admit_objects)
        self.node.every(params.max_age, self._watch_silence)

    def _set_stale(self, name: str, stale: bool) -> None:
        (self._stale.add if stale else self._stale.discard)(name)
        self.node.diagnostics.set_stale(self._stale)

    def _watch_silence(self) -> None:
        self._set_stale(OBJECTS, time.monotonic() - self._last_input > self.params.max_age)

    def _rebuild(self) -> None:
        lanes, stops = self._lanes, self._stop_lines
        if lanes is None:
            return
        if stops is not None and not same_map(stops, lanes):
            self.node.diagnostics.warn(
                f"stop lines of {stops.map_id}/{stops.content_hash} do not match lanes of "
                f"{lanes.map_id}/{lanes.content_hash}: predicting without stop lines"
            )
            stops = None
        self.predictor.set_map(build_graph(lanes, stops, self.params))
        self._map_ref = None if stops is None else MapRef.of(lanes)
        self.node.settle()  # the map and its graph live until the next map
        self.node.diagnostics.count("map_loaded")
        self._set_stale("map/lanes", False)
        self.node.log.info(
            "map_loaded",
            map_id=lanes.map_id,
            lanes=len(lanes.lanes),
            stop_lines=0 if stops is None else len(stops.stop_lines),
        )

    def _on_lanes(self, msg: MapLanes, _env: Envelope) -> None:
        # The map service republishes its latched map periodically: same hash, nothing to rebuild.
        if self._lanes is not None and same_map(self._lanes, msg):
            return
        self._lanes = msg
        self._rebuild()

    def _on_stop_lines(self, msg: StopLines, _env: Envelope) -> None:
        if self._stop_lines is not None and same_map(self._stop_lines, msg):
            return
        self._stop_lines = msg
        self._rebuild()

    def _admit_objects(self, msg: ObjectList, _env: Envelope) -> str | None:
        self._last_input = time.monotonic()
        return self._stamps.admit(msg.stamp)

    def _on_objects(self, msg: ObjectList, env: Envelope) -> None:
        self._set_stale(OBJECTS, False)
        last = self._stepped_stamp
        if went_back(last, msg.stamp, self._stamps.restart_gap):
            # only a restart admitted by SourceStamps comes this far back
            self.predictor.reset()
            self.node.diagnostics.count("restarts")
            self.node.log.info("restart", last=last, stamp=msg.stamp, gap=round(msg.stamp - last, 3))
        self._stepped_stamp = msg.stamp
        result = self.predictor.step(msg.objects, msg.stamp)
        for _, reason in result.rejected:
            self.node.reject(OBJECTS, f"agent rejected: {reason}")
        if self.predictor.graph is None:
            self.node.diagnostics.count("cycles_without_map")
        self._pub.put(
            to_message(result, msg.objects, stamp=msg.stamp, source_seq=env.seq, map_ref=self._map_ref),
            stamp=msg.stamp,
        )
        if self._pub_v2 is not None:
            self._pub_v2.put(
                to_v2_message(result, msg.objects, stamp=msg.stamp, source_seq=env.seq, map_ref=self._map_ref),
                stamp=msg.stamp,
            )
        if self._pub_v1 is not None:
            self._pub_v1.put(
                to_v1_message(result, msg.objects, stamp=msg.stamp, source_seq=env.seq), stamp=msg.stamp
            )
        self.node.diagnostics.count("cycles")

    def run(self) -> None:
        self.node.run()

