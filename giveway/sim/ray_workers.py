"""``giveway eval --ray ADDRESS --jobs N``: the episodes of ``--jobs`` on N Ray actors of a
cluster (or of a Ray instance started for the run, ``--ray local``), each actor a worker
as giveway.sim.workers has them: a pipeline of its own in a key space of its own, the
serial run's episodes in the serial order at the serial run's pipeline times, so the JSON
is the serial run's.

An actor is handed the next episode when it returns one, so its episodes come in
increasing order. Where the job's files are not on the actor's node (another computer of
the cluster), the actor builds a suite's or a generated scenario from its name into a
folder of its own (the same network, routes and seeds: both are drawn from the name and
the episode seed); a scenario from ``--net``/``--routes`` files must be on a path every
node sees. The decisions (``--decisions``) come back with each result; SUMO's output
(``--keep-sumo-output``) stays on the node that ran the episode.

Every node needs this package with the ``ray`` extra installed and SUMO on its PATH.
"""

import shutil
import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from giveway.sim import scenarios
from giveway.sim.jobs import in_serial_order, merge_decision_lines, worker_count
from giveway.sim.results import Result
from giveway.sim.scenarios import Scenario
from giveway.sim.workers import EpisodeRunner, Job

LOCAL = "local"  # --ray local: a Ray instance of this machine, for this run only
CLOSE_TIMEOUT = 30.0  # [s] for an actor to stop its pipeline before it is killed


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install 'giveway[ray]'") from None
    return ray


def on_this_node(sc: Scenario, folder: Path) -> Scenario:
    """``sc`` if its files are here; else the same scenario built from its name into
    ``folder`` (suite and generated scenarios); an error for other files."""
    if sc.net.is_file() and sc.routes.is_file():
        return sc
    try:
        scenarios.names(sc.name)
    except KeyError:
        raise FileNotFoundError(
            f"{sc.net} or {sc.routes} is not on this Ray node: put the --net/--routes files on a "
            "path every node sees"
        ) from None
    built = scenarios.build(sc.name, folder, sc.episode_seed)
    if (built.sumo_seed, built.ego_depart) != (sc.sumo_seed, sc.ego_depart):
        raise RuntimeError(f"{sc.name} episode {sc.episode_seed} builds differently on this node")
    return built


class EpisodeActor:
    """Worker ``k`` as a Ray actor (made remote by :func:`run_on_ray`)."""

    def __init__(self, k: int, job: Job) -> None:
        for folder in (job.outdir, job.workdir):
            folder.mkdir(parents=True, exist_ok=True)
        self._here = Path(tempfile.mkdtemp(prefix=f"giveway-ray-job{k}-"))
        from giveway.sim.eval import DecisionLog

        self._log = DecisionLog() if job.decisions else None
        self._runner = EpisodeRunner(k, job, log=self._log)

    def run(self, i: int) -> tuple[Result, list[str]]:
        """Episode ``i``'s result and the decisions since the last episode's."""
        result = self._runner.run(i, on_this_node(self._runner.job.episodes[i], self._here))
        return result, self._log.take() if self._log is not None else []

    def close(self) -> list[str]:
        """The pipeline stopped and the scenarios built here removed; the last decisions."""
        try:
            self._runner.close()
        finally:
            shutil.rmtree(self._here, ignore_errors=True)
        return self._log.take() if self._log is not None else []


def run_on_ray(
    address: str, job: Job, jobs: int, *, done: Callable[[Result], None], decisions_path: str | None = None
) -> list[Result]:
    """The job's results in the serial order, run on ``jobs`` actors of the Ray cluster at
    ``address`` (``local``: a Ray instance started for this run); ``done`` is called as each
    one finishes."""
    ray = _ray()
    # absolute paths: an actor's working folder is not this process's
    episodes = [replace(sc, net=sc.net.resolve(), routes=sc.routes.resolve()) for sc in job.episodes]
    job = replace(job, episodes=episodes, outdir=job.outdir.resolve(), workdir=job.workdir.resolve())
    n = worker_count(jobs, len(episodes))
    local = address == LOCAL
    if local:
        ray.init(num_cpus=n, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    actors: list[Any] = []
    try:
        remote = ray.remote(num_cpus=1, max_restarts=0)(EpisodeActor)
        actors = [remote.remote(k, job) for k in range(n)]
        try:
            finished, lines = _collect(ray, actors, len(episodes), done)
        except BaseException:
            _close(ray, actors)  # stop what pipelines can stop before the actors are killed
            raise
        for k, extra in enumerate(_close(ray, actors, strict=True)):
            lines[k] += extra
    finally:
        for actor in actors:
            ray.kill(actor)  # its pipeline's processes go with it (they die with their parent)
        if local:
            ray.shutdown()
    if job.decisions and decisions_path is not None:
        order = [(sc.name, sc.episode_seed) for sc in episodes]
        merged = merge_decision_lines(lines, order)
        Path(decisions_path).write_text("".join(line + "\n" for line in merged))
    return in_serial_order(finished, len(episodes))


def _close(ray: Any, actors: list[Any], *, strict: bool = False) -> list[list[str]]:
    """Every actor's pipeline stopped, within ``CLOSE_TIMEOUT`` for all, and the decision
    lines each still had; errors are raised only if ``strict``."""
    refs = [actor.close.remote() for actor in actors]
    try:
        return ray.get(refs, timeout=CLOSE_TIMEOUT)
    except Exception:
        if strict:
            raise
        return [[] for _ in actors]


def _collect(
    ray: Any, actors: list[Any], n: int, done: Callable[[Result], None]
) -> tuple[dict[int, Result], list[list[str]]]:
    """Results by episode index, handing each actor the next episode as it returns one, and
    each actor's decision lines; the first error ends the run."""
    finished: dict[int, Result] = {}
    lines: list[list[str]] = [[] for _ in actors]
    pending: dict[Any, tuple[int, int]] = {}
    upcoming = iter(range(n))
    for k, actor in enumerate(actors):
        i = next(upcoming, None)
        if i is not None:
            pending[actor.run.remote(i)] = (k, i)
    while pending:
        [ref], _ = ray.wait(list(pending), num_returns=1)
        k, i = pending.pop(ref)
        try:
            result, new_lines = ray.get(ref)
        except ray.exceptions.RayError as exc:
            raise RuntimeError(f"ray job {k}, episode {i}: {exc}") from None
        finished[i] = result
        lines[k] += new_lines
        done(result)
        nxt = next(upcoming, None)
        if nxt is not None:
            pending[actors[k].run.remote(nxt)] = (k, nxt)
    return finished, lines
