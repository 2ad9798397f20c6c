"""``giveway eval --jobs N``, the pure part: how many workers, the key space each one's
pipeline lives in, and putting what they finished, in whatever order, back in the serial
run's order (the processes are giveway.sim.workers')."""

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import TypeVar

from giveway.schemas.keys import KeySpace

T = TypeVar("T")


def worker_count(jobs: int, episodes: int) -> int:
    """Workers for ``episodes`` episodes with ``--jobs jobs``: never more than episodes."""
    if jobs < 1:
        raise ValueError(f"--jobs must be at least 1, not {jobs}")
    return max(1, min(jobs, episodes))


def vehicle_name(job: int, base: str = "ego") -> str:
    """The vehicle id (``giveway/<vehicle>/...``) of worker ``job``'s pipeline: one key space
    per worker, so no message of one pipeline can reach another's, even on a shared router."""
    if job < 0:
        raise ValueError(f"a worker's number is not negative, not {job}")
    return KeySpace(f"{base}-job{job}").vehicle


def in_serial_order(finished: Mapping[int, T], n: int) -> list[T]:
    """The results of episodes ``0..n-1`` (keyed by their index in the serial run's episode
    list) in the serial run's order; an error when one is missing or unknown."""
    missing = sorted(set(range(n)) - finished.keys())
    extra = sorted(finished.keys() - set(range(n)))
    if missing or extra:
        raise ValueError(f"episodes missing {missing}, unknown {extra}")
    return [finished[i] for i in range(n)]


def merge_decision_lines(
    per_job: Iterable[Sequence[str]], order: Sequence[tuple[str, int]]
) -> list[str]:
    """Every worker's ``--decisions`` lines as one file: first the lines of no episode (each
    pipeline's start-up fail-safes), worker by worker, then each episode's lines in the
    serial order of ``order`` ((scenario, episode seed) per episode), each episode's in the
    order its worker wrote them. Only one worker ran an episode, so nothing interleaves."""
    before: list[str] = []
    by_episode: dict[tuple[str, int], list[str]] = {key: [] for key in order}
    for lines in per_job:
        for line in lines:
            row = json.loads(line)
            key = (row["scenario"], row["episode"])
            if row["scenario"] is None:
                before.append(line)
            elif key in by_episode:
                by_episode[key].append(line)
            else:
                raise ValueError(f"a decision of an episode not in the run: {key}")
    return before + [line for key in order for line in by_episode[key]]
