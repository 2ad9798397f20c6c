"""Bird's-eye PNG of an episode: lanes, ego's path and track, other vehicles, where ego yielded."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import sumolib  # noqa: E402

from giveway.sim.results import Result, Trace  # noqa: E402


def birdseye(net_file: Path, trace: Trace, result: Result, out: Path) -> Path:
    net = sumolib.net.readNet(str(net_file), withInternal=True)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=110)
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            xs, ys = zip(*lane.getShape(), strict=True)
            ax.plot(
                xs, ys, color="0.8", lw=2.5 if not edge.getID().startswith(":") else 1.0, zorder=1
            )
    for lane_id in trace.route_lanes:
        xs, ys = zip(*net.getLane(lane_id).getShape(), strict=True)
        ax.plot(xs, ys, color="tab:blue", lw=1.2, ls="--", zorder=2)
    for track in trace.others.values():
        xs, ys = zip(*track, strict=True)
        ax.plot(xs, ys, color="0.45", lw=0.6, alpha=0.6, zorder=3)
        ax.plot(xs[-1], ys[-1], "s", color="0.35", ms=3, zorder=3)
    if trace.ego_xy:
        xs, ys = zip(*trace.ego_xy, strict=True)
        ax.plot(xs, ys, color="tab:red", lw=2.0, label="ego", zorder=4)
    for i, (x, y, state) in enumerate(trace.yield_points):
        ax.plot(
            x, y, "o", color="orange", ms=9, mec="k", zorder=5, label="yield" if i == 0 else None
        )
        ax.annotate(state, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    verdict = "success" if result.success else "FAILED"
    ax.set_title(
        f"{result.scenario} episode {result.episode_seed}, policy {result.policy}: {verdict}\n"
        f"collision={result.collision} conflicts={result.conflicts} disturbances={result.disturbances} "
        f"deadlock={result.deadlock} time through={result.time_through_s}"
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
