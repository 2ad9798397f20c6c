"""``giveway eval --jobs N``: one policy's episodes on N worker processes, each with a
pipeline of its own (router, services, bridge link) in a key space of its own
(giveway.sim.jobs.vehicle_name), sharing nothing but the episode list and SUMO's output
folder, where every episode writes files of its own names.

Same JSON as a serial run: each worker takes the next episode of the serial list from one
queue, so its episodes come in the serial order and its pipeline time only moves forward,
and runs it at the very pipeline time the serial run gives it (runner.stamp_bases);
results come back in the serial order, whatever order they finished in. What an episode
gives does not depend on the episodes before it on the same pipeline (README, "Lockstep
runs"; the warm-up settles the services before each one), which the --jobs test checks:
with 3 episodes on 2 workers, one runs the third right after the first, the other the
second on a fresh pipeline.

Stopping: a worker ignores Ctrl-C (the parent decides), stops its pipeline on SIGTERM, and
both it and its pipeline's processes get SIGTERM from the kernel when their parent dies.
"""

import contextlib
import multiprocessing as mp
import os
import queue
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from giveway.launcher import processes
from giveway.runtime.config import RuntimeConfig
from giveway.sim.jobs import in_serial_order, merge_decision_lines, vehicle_name, worker_count
from giveway.sim.params import SimParams
from giveway.sim.results import Result
from giveway.sim.runner import run_policy, stamp_bases
from giveway.sim.scenarios import Scenario

STOP_GRACE = 20.0  # [s] for a worker to stop its pipeline (services 5 s, then the router 5 s)
POLL = 0.5  # [s] between looks at the workers while no result comes


@dataclass(frozen=True)
class Job:
    """What every worker gets: the serial run's episodes and their pipeline times."""

    policy: str
    episodes: list[Scenario]
    bases: list[float]  # [s] each episode's stamp base, as in the serial run
    params: SimParams
    outdir: Path
    workdir: Path
    noise: str
    settings: dict[str, tuple[str, ...]]
    decisions: bool  # keep every YieldDecision of the giveway policy (workdir/decisions/job<k>.jsonl)

    @classmethod
    def of(
        cls, policy: str, episodes: list[Scenario], *, params: SimParams, outdir: Path, workdir: Path, noise: str,
        settings: dict[str, tuple[str, ...]], decisions: bool,
    ) -> "Job":
        """The job of a run: its episodes at the serial run's pipeline times; decisions kept
        only where asked for and the policy is giveway's."""
        return cls(
            policy, list(episodes), stamp_bases(len(episodes), params.bridge), params,
            outdir, workdir, noise, settings, decisions and policy == "giveway",
        )


def run_parallel(
    job: Job, jobs: int, *, done: Callable[[Result], None], decisions_path: str | None = None
) -> list[Result]:
    """The job's results in the serial order, on ``jobs`` worker processes; ``done`` is called
    as each one finishes. ``decisions_path``: the giveway policy's decisions, as a serial run
    writes them."""
    episodes, workdir = job.episodes, job.workdir
    n = worker_count(jobs, len(episodes))
    ctx = mp.get_context("spawn")  # no fork of a process with threads (the progress bar's)
    tasks, answers = ctx.Queue(), ctx.Queue()
    for i in range(len(episodes)):
        tasks.put(i)
    for _ in range(n):
        tasks.put(None)
    procs = [
        ctx.Process(target=work, args=(k, os.getpid(), job, tasks, answers), name=f"giveway-eval-job{k}")
        for k in range(n)
    ]
    try:
        for proc in procs:
            proc.start()
        finished = _collect(procs, answers, len(episodes), done)
    except BaseException:
        _stop(procs, at_once=True)
        raise
    _stop(procs, at_once=False)
    if job.decisions and decisions_path is not None:
        _merge_decisions(workdir / "decisions", n, job.episodes, Path(decisions_path))
    return in_serial_order(finished, len(episodes))


def _collect(procs: list, answers: Any, n: int, done: Callable[[Result], None]) -> dict[int, Result]:
    """Results by episode index as they come; an error when a worker reports one or dies."""
    finished: dict[int, Result] = {}
    while len(finished) < n:
        try:
            kind, who, payload = answers.get(timeout=POLL)
        except queue.Empty:
            gone = [f"job {k} (exit {p.exitcode})" for k, p in enumerate(procs) if p.exitcode not in (None, 0)]
            if gone:
                raise RuntimeError(f"eval workers died: {', '.join(gone)}") from None
            if all(p.exitcode == 0 for p in procs):
                raise RuntimeError("the eval workers ended with episodes left") from None
            continue
        if kind == "error":
            raise RuntimeError(f"job {who}: {payload}")
        finished[who] = payload
        done(payload)
    return finished


def _stop(procs: list, *, at_once: bool) -> None:
    """Every worker ended: asked with SIGTERM (at once, or after ``STOP_GRACE`` for those
    finishing on their own), killed when they have not all ended another ``STOP_GRACE``
    later; one that never started is skipped."""
    procs = [proc for proc in procs if proc.pid is not None]
    if not at_once:
        _join_all(procs, STOP_GRACE)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    _join_all(procs, STOP_GRACE)
    for proc in procs:
        if proc.is_alive():
            proc.kill()
            proc.join()


def _join_all(procs: list, limit: float) -> None:
    """Wait until every one of ``procs`` has ended or ``limit`` [s] have passed, all together."""
    deadline = time.monotonic() + limit
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))


def _merge_decisions(folder: Path, n: int, episodes: list[Scenario], out: Path) -> None:
    per_job = [
        (folder / f"job{k}.jsonl").read_text().splitlines() if (folder / f"job{k}.jsonl").exists() else []
        for k in range(n)
    ]
    order = [(sc.name, sc.episode_seed) for sc in episodes]
    lines = merge_decision_lines(per_job, order)
    out.write_text("".join(line + "\n" for line in lines))


# -- the worker process ------------------------------------------------------------------


def _stop_once(signum: int, _frame: object) -> None:
    """SIGTERM: leave the episode and stop the pipeline; a second one does not cut that short."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise SystemExit(128 + signum)


def work(k: int, parent: int, job: Job, tasks: Any, answers: Any) -> None:
    """Worker ``k``: episodes from ``tasks`` until its None, each result (or the error that
    ended it) to ``answers``."""
    # a handler, not SIG_IGN: the pipeline's processes must not inherit an ignored Ctrl-C
    signal.signal(signal.SIGINT, lambda *_: None)
    signal.signal(signal.SIGTERM, _stop_once)
    processes.exit_with_parent(parent)
    log = None
    if job.decisions:
        from giveway.sim.eval import DecisionLog

        (job.workdir / "decisions").mkdir(parents=True, exist_ok=True)
        log = DecisionLog(job.workdir / "decisions" / f"job{k}.jsonl")
    runner = EpisodeRunner(k, job, log=log)
    try:
        try:
            for i in _indices(tasks):
                answers.put(("result", i, runner.run(i)))
        finally:
            runner.close()  # the pipeline stops before an error is told (the parent then stops all)
    except Exception as exc:
        message = str(exc) if isinstance(exc, RuntimeError) else traceback.format_exc()
        answers.put(("error", k, message))


def _indices(tasks: Any) -> Iterator[int]:
    while (i := tasks.get()) is not None:
        yield i


class EpisodeRunner:
    """Worker ``k``'s episodes of ``job``, one at a time, in increasing index order. For the
    giveway policy a pipeline of its own (in worker ``k``'s key space), started on its first
    episode's network as the serial run starts its one and kept across its episodes; its
    decisions go to ``log`` (``started``, called per decision, ``close``)."""

    def __init__(self, k: int, job: Job, *, log: Any = None) -> None:
        self.k, self.job, self.log = k, job, log
        self._resources = contextlib.ExitStack()
        self._stack: Any = None
        self._link: Any = None

    def run(self, i: int, episode: Scenario | None = None) -> Result:
        """Episode ``i`` of the job (``episode``: the same episode's files where this process
        finds them, if not where the job names them) at the serial run's pipeline time."""
        job = self.job
        sc = episode or job.episodes[i]
        if job.policy != "giveway":
            [result] = run_policy(job.policy, [sc], job.params, job.outdir, noise=job.noise, stamp_offset=job.bases[i])
            return result
        if self._link is None:
            self._start(sc)
        [result] = run_policy(
            "giveway", [sc], job.params, job.outdir, stack=self._stack, link=self._link,
            noise=job.noise, stamp_offset=job.bases[i],
            on_start=self.log.started if self.log is not None else None,
        )
        return result

    def _start(self, sc: Scenario) -> None:
        from giveway.sim.pipeline import PipelineLink
        from giveway.sim.stack import Stack

        vehicle = vehicle_name(self.k)
        logs = self.job.workdir / "logs" / f"job{self.k}"
        stack = self._resources.enter_context(
            Stack(logs, vehicle=vehicle, settings=self.job.settings, die_with_parent=True)
        )
        stack.start(sc.net)
        self._stack = stack
        self._link = PipelineLink(RuntimeConfig(connect=[stack.endpoint], vehicle=vehicle), on_decision=self.log)
        self._resources.callback(self._link.close)

    def close(self) -> None:
        """The pipeline stopped (link, services, router) and the log closed."""
        try:
            self._resources.close()
        finally:
            if self.log is not None:
                self.log.close()
