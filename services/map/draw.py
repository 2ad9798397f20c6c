"""PNG of a map: lanes, yield lanes highlighted, stop lines coloured by kind (matplotlib, Agg).

Real maps are often several clusters far apart, so an overview is paired with a
zoom on the area that holds the stop lines, where each line is drawn across its lane.
"""

from pathlib import Path

import numpy as np

from giveway.services.map.model import STOP_LINE_KINDS, MapModel

COLOURS = {"yield": "#e6a100", "stop": "#d62728", "traffic_light": "#2ca02c", "all_way_stop": "#9467bd"}
ZOOM_MARGIN = 25.0  # [m] around the stop lines in the zoomed panel


def draw_map(model: MapModel, out: str | Path, title: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    zoom = _zoom_box(model)
    panels = 2 if zoom is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(9 * panels, 8), dpi=110, squeeze=False)
    _draw(axes[0, 0], model, bars=zoom is None)
    axes[0, 0].set_title("overview" if zoom is not None else "")
    if zoom is not None:
        (x0, y0), (x1, y1) = zoom
        axes[0, 0].add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", color="k", lw=0.8))
        _draw(axes[0, 1], model, bars=True)
        axes[0, 1].set_xlim(x0, x1)
        axes[0, 1].set_ylim(y0, y1)
        axes[0, 1].set_aspect("equal", adjustable="box")
        axes[0, 1].set_title("stop lines (dashed box)")
    axes[0, -1].legend(loc="upper right", fontsize=9, framealpha=0.9)
    fig.suptitle(title or f"{model.map_id} ({model.source_format}): {len(model.lanes)} lanes, "
                 f"{len(model.stop_lines)} stop lines")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def _zoom_box(model: MapModel):
    if not model.stop_lines:
        return None
    pts = np.array([s.pose[:2] for s in model.stop_lines])
    lo, hi = pts.min(axis=0) - ZOOM_MARGIN, pts.max(axis=0) + ZOOM_MARGIN
    everything = np.vstack([lane.waypoints[:, :2] for lane in model.lanes.values()])
    if np.ptp(everything, axis=0).max() < 2.0 * (hi - lo).max():
        return None  # the stop lines already fill most of the map
    side = (hi - lo).max()
    mid = (lo + hi) / 2.0
    return mid - side / 2.0, mid + side / 2.0


def _draw(ax, model: MapModel, *, bars: bool) -> None:
    yield_lanes = {s.lane for s in model.stop_lines if s.kind == "yield"}
    for lane in model.lanes.values():
        if lane.id not in yield_lanes:
            wp = lane.waypoints
            ax.plot(wp[:, 0], wp[:, 1], color="#9aa5b1" if lane.is_junction else "#4a5560", lw=0.8, zorder=1)
    for lane_id in sorted(yield_lanes):
        wp = model.lanes[lane_id].waypoints
        ax.plot(wp[:, 0], wp[:, 1], color=COLOURS["yield"], lw=4.0, alpha=0.55, zorder=2)
    # Yield lines last and thinnest: where a lane has a traffic light too, both stay visible.
    for order, kind in enumerate(sorted(STOP_LINE_KINDS, key=lambda k: k == "yield")):
        lines = [s for s in model.stop_lines if s.kind == kind]
        if not lines:
            continue
        label = f"{kind} stop line ({len(lines)})"
        if bars:
            for i, s in enumerate(lines):
                x, y, yaw = s.pose
                half = model.lanes[s.lane].width / 2.0
                nx, ny = -np.sin(yaw) * half, np.cos(yaw) * half
                ax.plot([x - nx, x + nx], [y - ny, y + ny], color=COLOURS[kind], lw=6.0 - order, zorder=3 + order,
                        solid_capstyle="butt", label=label if i == 0 else None)
        else:
            pts = np.array([s.pose[:2] for s in lines])
            ax.scatter(pts[:, 0], pts[:, 1], s=30, color=COLOURS[kind], zorder=3, label=label)
    if yield_lanes:
        ax.plot([], [], color=COLOURS["yield"], lw=4.0, alpha=0.55, label=f"yield lane ({len(yield_lanes)})")
    ax.plot([], [], color="#4a5560", lw=0.8, label="lane")
    if any(lane.is_junction for lane in model.lanes.values()):
        ax.plot([], [], color="#9aa5b1", lw=0.8, label="junction lane")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
