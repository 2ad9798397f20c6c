"""The perception noise model, pure: what a noise profile (sim.yaml ``noise``) makes of the
ground truth of one frame — the field of view, missed detections, Gaussian errors, turn
signals not read, ghost objects — and the latency that delays each frame. Every random
draw comes from the episode's seeded ``random.Random``, in a fixed order, and only for a
profile entry that is not zero, so a profile without ghosts draws what it always drew.
giveway.sim.perception reads the truth from SUMO."""

import math
import random
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Generic, TypeVar

from giveway.schemas.v1 import ObjectList, TrackedObject
from giveway.schemas.v1.objects import ObjectClass, TurnSignal
from giveway.sim.params import NoiseProfile

T = TypeVar("T")
GHOST_SIZE = (4.5, 1.8, 1.5)  # [m] a ghost's length, width, height: a car's box


@dataclass(frozen=True)
class Truth:
    """One other vehicle as the simulator has it: centre pose, speed, box, class, indicator."""

    vid: str
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s]
    length: float  # [m]
    width: float  # [m]
    height: float  # [m]
    object_class: ObjectClass
    turn_signal: TurnSignal | None


def tracked(tid: int, seen: Truth) -> TrackedObject:
    """What perception saw as a TrackedObject, its values kept inside the schema's bounds."""
    return TrackedObject(
        track_id=tid,
        x=seen.x,
        y=seen.y,
        yaw=math.remainder(seen.yaw, math.tau),
        v=min(seen.v, 99.0),
        width=min(seen.width, 5.0),
        length=min(seen.length, 30.0),
        height=min(seen.height, 6.0),
        object_class=seen.object_class,
        turn_signal=seen.turn_signal,
    )


def perceive(
    truth: Sequence[Truth],
    ego_xy: tuple[float, float],
    noise: NoiseProfile,
    fov: float,
    rng: random.Random,
    track_id: Callable[[str], int],
) -> list[TrackedObject]:
    """The vehicles within ``fov`` [m] of ego, each missed with ``miss_probability``, with
    Gaussian errors on position, heading and speed and its indicator not read with
    ``signal_miss_probability``. A vehicle gets its track id once it is in the field of
    view, seen or missed."""
    n = noise
    objs = []
    for obj in truth:
        x, y, yaw, v = obj.x, obj.y, obj.yaw, obj.v
        if math.hypot(x - ego_xy[0], y - ego_xy[1]) > fov:
            continue
        tid = track_id(obj.vid)
        if n.miss_probability and rng.random() < n.miss_probability:
            continue
        if n.position_sigma:
            x += rng.gauss(0.0, n.position_sigma)
            y += rng.gauss(0.0, n.position_sigma)
        if n.heading_sigma:
            yaw += rng.gauss(0.0, n.heading_sigma)
        if n.speed_sigma:
            v = max(0.0, v + rng.gauss(0.0, n.speed_sigma))
        signal = obj.turn_signal
        if n.signal_miss_probability and rng.random() < n.signal_miss_probability:
            signal = None
        objs.append(tracked(tid, replace(obj, x=x, y=y, yaw=yaw, v=v, turn_signal=signal)))
    return objs


@dataclass
class Ghost:
    """An object where there is none, moving straight while it lasts."""

    truth: Truth
    frames_left: int


class Ghosts:
    """Ghost objects (clutter, reflections): each frame one appears with the chance
    ``ghost_rate`` · step (a Poisson stream of ``ghost_rate`` per second), anywhere in the
    field of view around ego (uniform over its disc), heading anywhere, at a speed drawn
    uniformly up to ``ghost_max_speed``; it moves straight at that speed for
    ``ghost_duration`` and is gone. Each ghost has a track id of its own, named
    ``ghost-<n>`` where the track ids are given out."""

    def __init__(self, noise: NoiseProfile, step: float) -> None:
        self.chance = noise.ghost_rate * step
        self.frames = max(1, round(noise.ghost_duration / step))
        self.max_speed = noise.ghost_max_speed
        self.step = step
        self.live: list[Ghost] = []
        self.count = 0

    def frame(
        self, ego_xy: tuple[float, float], fov: float, rng: random.Random, track_id: Callable[[str], int]
    ) -> list[TrackedObject]:
        """This frame's ghosts: the live ones a step on, a new one now and then."""
        if not self.chance:
            return []
        for g in self.live:
            t = g.truth
            dx, dy = math.cos(t.yaw) * t.v * self.step, math.sin(t.yaw) * t.v * self.step
            g.truth = replace(t, x=t.x + dx, y=t.y + dy)
            g.frames_left -= 1
        self.live = [g for g in self.live if g.frames_left > 0]
        if rng.random() < self.chance:
            self.live.append(Ghost(self._draw(ego_xy, fov, rng), self.frames))
        return [tracked(track_id(g.truth.vid), g.truth) for g in self.live]

    def _draw(self, ego_xy: tuple[float, float], fov: float, rng: random.Random) -> Truth:
        self.count += 1
        r, bearing = fov * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        length, width, height = GHOST_SIZE
        return Truth(
            vid=f"ghost-{self.count}",
            x=ego_xy[0] + r * math.cos(bearing),
            y=ego_xy[1] + r * math.sin(bearing),
            yaw=rng.uniform(-math.pi, math.pi),
            v=rng.uniform(0.0, self.max_speed),
            length=length,
            width=width,
            height=height,
            object_class="car",
            turn_signal=None,
        )


class Delay(Generic[T]):
    """Latency: what is put in at a frame comes out ``round(latency / step)`` frames later
    (None until then); the stamp it carries stays the one it was seen at."""

    def __init__(self, latency: float, step: float) -> None:
        self.frames = round(latency / step)
        self.queue: deque[T] = deque()

    def __call__(self, item: T) -> T | None:
        self.queue.append(item)
        if len(self.queue) > self.frames:
            return self.queue.popleft()
        return None



class NoisyView:
    """One episode's perception through a noise profile: each frame's truth in (every other
    vehicle), the ObjectList due after the profile's latency out — the vehicles within the
    field of view (the profile's ``range``, else ``fov``) as perceived, and the ghosts."""

    def __init__(self, noise: NoiseProfile, fov: float, rng: random.Random, step: float) -> None:
        self.noise = noise
        self.fov = noise.range or fov
        self.rng = rng
        self.delay: Delay[ObjectList] = Delay(noise.latency, step)
        self.ghosts = Ghosts(noise, step)

    def observe(
        self, stamp: float, truth: Sequence[Truth], ego_xy: tuple[float, float], track_id: Callable[[str], int]
    ) -> ObjectList | None:
        objs = perceive(truth, ego_xy, self.noise, self.fov, self.rng, track_id)
        objs += self.ghosts.frame(ego_xy, self.fov, self.rng, track_id)
        return self.delay(ObjectList(stamp=stamp, objects=objs))
