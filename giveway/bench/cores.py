"""What every in-process benchmark of the cores starts from: the synthetic scene, its map
messages and ego's route, the services' default parameters and a predictor on that map."""

from dataclasses import dataclass

from giveway.bench.scene import SyntheticScene
from giveway.runtime.params import load_params
from giveway.schemas import v1
from giveway.services.fsm.params import DEFAULT_PARAMS as FSM_PARAMS
from giveway.services.fsm.params import FsmParams
from giveway.services.prediction.params import DEFAULT_PARAMS as PREDICTION_PARAMS
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.yield_decider.params import DEFAULT_PARAMS as DECIDER_PARAMS
from giveway.services.yield_decider.params import DeciderParams


@dataclass(frozen=True)
class CoreBench:
    scene: SyntheticScene
    lanes: v1.MapLanes
    stop_lines: v1.StopLines
    route: v1.EgoRoute
    prediction: PredictionParams
    decider: DeciderParams
    fsm: FsmParams
    predictor: Predictor


def core_bench(n_agents: int) -> CoreBench:
    scene = SyntheticScene(n_agents)
    lanes, stop_lines = scene.map_messages()
    pp = load_params(PredictionParams, PREDICTION_PARAMS)
    return CoreBench(
        scene,
        lanes,
        stop_lines,
        scene.route(0.0),
        pp,
        load_params(DeciderParams, DECIDER_PARAMS),
        load_params(FsmParams, FSM_PARAMS),
        Predictor(pp, build_graph(lanes, stop_lines, pp)),
    )
