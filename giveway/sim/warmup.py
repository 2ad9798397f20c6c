"""The pipeline's warm-up before an episode: the same settled state before every episode,
however fast the services came up."""

import time
from collections.abc import Callable

from giveway.schemas.v1 import EgoState, ObjectList
from giveway.sim.params import BridgeParams
from giveway.sim.pipeline import PipelineLink

WARMUP_LEAD = 60.0  # [s] pipeline time reserved before ego's departure for the warm-up frames
WARMUP_FRAMES = 20  # clean lockstep frames after the pipeline is up: 2 s, above every hold time
# [s] pipeline-time jump before those frames, above the decider's and the FSM's restart_gap
# (5 s): both restart there, so however many frames the pipeline took to come up, the
# episode starts from the same state
WARMUP_RESTART_GAP = 10.0


def warm_up(
    link: PipelineLink,
    start: EgoState,
    *,
    bridge: BridgeParams,
    health: Callable[[], list[str]],
) -> None:
    """Bring the pipeline to the same state before every episode, however fast it came up.

    Samples put before Zenoh has routed the services' subscriptions are lost, and services
    that have not seen every input yet answer fail-safe; both depend on start-up timing.
    So ego's departure pose (with an empty ObjectList) is published at 10 Hz of pipeline
    time, up to ``WARMUP_LEAD`` before the departure, until an answer comes back whose
    decision is not fail-safe; then, after a jump of ``WARMUP_RESTART_GAP`` in pipeline
    time that restarts the decider and the FSM (how many frames came before must not
    show, e.g. in the phase of the FSM's speed ramp), ``WARMUP_FRAMES`` lockstep frames
    end just before the departure, so every hold timer has run out and the episode starts
    from a settled state.
    A dead service ends the wait at once; no answer within ``startup_timeout`` is an error.
    """
    bp = bridge
    t0 = start.stamp

    def frame(stamp: float) -> int:
        link.publish_state(start.model_copy(update={"stamp": stamp}))
        return link.publish_objects(ObjectList(stamp=stamp, objects=[]))

    deadline = time.monotonic() + bp.startup_timeout
    first = t0 - WARMUP_LEAD
    k, answered = 0, 0
    while True:
        if time.monotonic() > deadline:
            raise RuntimeError(
                f"the pipeline gave no usable answer within {bp.startup_timeout} s"
            )
        dead = health()
        if dead:
            raise RuntimeError(f"pipeline processes died: {', '.join(dead)}")
        stamp = first + 0.1 * k
        if stamp >= t0 - 0.1 * (WARMUP_FRAMES + 1) - WARMUP_RESTART_GAP:
            raise RuntimeError("the pipeline answered only fail-safe during the whole warm-up")
        sent = time.monotonic()
        answer = link.wait_answer(frame(stamp), 0.2)
        k += 1
        # 10 Hz of wall time too, so a service still loading the map has the time to finish
        time.sleep(max(0.0, 0.1 - (time.monotonic() - sent)))
        if answer is None or answer.source_seq is None:
            continue
        answered += 1
        if (
            answered >= 2
            and link.decision_kinds.get(answer.source_seq, "fail_safe") != "fail_safe"
        ):
            break
    for j in range(WARMUP_FRAMES, 0, -1):
        if link.wait_answer(frame(t0 - 0.1 * j), bp.lockstep_timeout) is None:
            raise RuntimeError("the pipeline stopped answering during the warm-up")
