"""The explaining figure of an episode: bird's-eye view above, timeline below (matplotlib).

Above: the lanes and stop lines, ego's path coloured by the FSM's state, the other vehicles'
paths near the stop line ego yielded at, where ego stopped (square) and went (triangle).
Below, on one time axis: ego's speed and the FSM's target speed, the FSM's state as bands,
the decision's kind as a strip, and the minimum TTC with the agent it belongs to.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from giveway.record.episode_data import EpisodeData  # noqa: E402
from giveway.record.visual import STATES, stop_line_ends  # noqa: E402

SIZE = (10.0, 12.0)  # [in] at DPI: 1000 x 1200 px
DPI = 100
VIEW = 70.0  # [m] half the side of the bird's-eye view, around the stop line ego yielded at
STATE_COLOURS = dict(zip(STATES, ("tab:green", "tab:cyan", "tab:purple", "tab:pink", "tab:red", "tab:orange",
                                  "gold", "khaki", "black"), strict=True))
KIND_COLOURS = {"no_yield_area": "0.7", "clear": "tab:green", "yield": "tab:red", "committed": "tab:orange",
                "fail_safe": "0.3"}


def render(data: EpisodeData, out: Path, title: str) -> Path:
    """Draw ``data`` into the PNG ``out`` (SIZE x DPI pixels)."""
    fig = plt.figure(figsize=SIZE, dpi=DPI)
    grid = fig.add_gridspec(4, 1, height_ratios=[3.2, 1.2, 0.35, 1.0], hspace=0.35)
    top = fig.add_subplot(grid[0])
    speed = fig.add_subplot(grid[1])
    kinds = fig.add_subplot(grid[2], sharex=speed)
    ttc = fig.add_subplot(grid[3], sharex=speed)
    _birdseye(top, data)
    _speeds(speed, data)
    _kinds(kinds, data)
    _ttc(ttc, data)
    top.set_title(title)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


def _birdseye(ax, data: EpisodeData) -> None:
    for lane in data.lanes.lanes if data.lanes else []:
        xs, ys = zip(*[(w[0], w[1]) for w in lane.waypoints], strict=True)
        ax.plot(xs, ys, color="0.85" if not lane.is_junction else "0.7", lw=2.0 if not lane.is_junction else 1.0,
                zorder=1)
    for s in data.stops.stop_lines if data.stops else []:
        (x0, y0), (x1, y1) = stop_line_ends(s.pose.x, s.pose.y, s.pose.yaw)
        ax.plot([x0, x1], [y0, y1], color="tab:red" if s.id == data.stop_line else "salmon", lw=2.5, zorder=2)
    for track, path in data.others.items():
        xs, ys = zip(*path, strict=True)
        ax.plot(xs, ys, color="0.4", lw=0.8, alpha=0.7, zorder=3)
        ax.annotate(str(track), path[-1], fontsize=7, color="0.3")
    for i in range(1, len(data.xy)):
        (xa, ya), (xb, yb) = data.xy[i - 1], data.xy[i]
        ax.plot([xa, xb], [ya, yb], color=STATE_COLOURS.get(data.state[i] or "", "0.5"), lw=3.0, zorder=4)
    for i in data.stopped:
        ax.plot(*data.xy[i], "s", color="white", mec="k", ms=9, zorder=5)
        ax.annotate(f"stop {data.t[i]:.1f} s", data.xy[i], xytext=(8, 8), textcoords="offset points", fontsize=8)
    for i in data.went:
        ax.plot(*data.xy[i], "^", color="white", mec="k", ms=9, zorder=5)
        ax.annotate(f"go {data.t[i]:.1f} s", data.xy[i], xytext=(8, -12), textcoords="offset points", fontsize=8)
    used = [s for s in STATES if s in set(data.state)]
    ax.legend(handles=[Patch(color=STATE_COLOURS[s], label=s) for s in used], loc="upper right", fontsize=8)
    cx, cy = _centre(data)
    ax.set_xlim(cx - VIEW, cx + VIEW)
    ax.set_ylim(cy - VIEW, cy + VIEW)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _centre(data: EpisodeData) -> tuple[float, float]:
    """The stop line ego yielded at, else the middle of ego's path."""
    line = next((s for s in (data.stops.stop_lines if data.stops else []) if s.id == data.stop_line), None)
    if line is not None:
        return line.pose.x, line.pose.y
    if not data.xy:
        return 0.0, 0.0
    return data.xy[len(data.xy) // 2]


def _bands(ax, data: EpisodeData) -> None:
    """The FSM's state as background bands."""
    start = 0
    for i in range(1, len(data.t) + 1):
        if i == len(data.t) or data.state[i] != data.state[start]:
            end = data.t[i] if i < len(data.t) else data.t[-1]
            ax.axvspan(data.t[start], end, color=STATE_COLOURS.get(data.state[start] or "", "white"), alpha=0.15)
            start = i


def _speeds(ax, data: EpisodeData) -> None:
    _bands(ax, data)
    ax.plot(data.t, data.speed, color="k", lw=1.5, label="ego speed")
    ax.plot(data.t, [v if v is not None else float("nan") for v in data.target], color="tab:blue", lw=1.0,
            ls="--", label="target speed")
    ax.set_ylabel("[m/s]")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)


def _kinds(ax, data: EpisodeData) -> None:
    dt = (data.t[1] - data.t[0]) if len(data.t) > 1 else 0.1
    for t, kind in zip(data.t, data.decision, strict=True):
        ax.axvspan(t, t + dt, color=KIND_COLOURS.get(kind or "", "white"), lw=0)
    ax.set_yticks([])
    ax.set_ylabel("decision", rotation=0, ha="right", va="center")
    used = [k for k in KIND_COLOURS if k in set(data.decision)]
    ax.legend(handles=[Patch(color=KIND_COLOURS[k], label=k) for k in used], loc="upper center",
              bbox_to_anchor=(0.5, -0.3), ncol=len(used) or 1, fontsize=8, frameon=False)


def _ttc(ax, data: EpisodeData) -> None:
    points = [(t, v, a) for t, v, a in zip(data.t, data.min_ttc, data.ttc_agent, strict=True) if v is not None]
    if points:
        ax.scatter([p[0] for p in points], [min(p[1], 10.0) for p in points], s=6, color="tab:red")
        last = None
        for t, v, agent in points:
            if agent != last and v < 10.0:
                ax.annotate(f"agent {agent}", (t, v), xytext=(2, 6), textcoords="offset points", fontsize=7)
            last = agent
    ax.set_ylim(0.0, 10.5)
    ax.set_ylabel("min TTC [s]")
    ax.set_xlabel("t [s] (simulation time)")
    ax.grid(alpha=0.3)
