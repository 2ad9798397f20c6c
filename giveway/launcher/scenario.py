"""Build a scenario's SUMO network once, where the map service can read it.

In containers a one-shot job runs ``giveway up --prepare-scenario DIR`` before the
map service and the bridge start; both then read ``DIR/map.net.xml``.
"""

import json
import shutil
from pathlib import Path


def prepare(workdir: str | Path, name: str, seed: int) -> Path:
    """Build ``name`` under ``workdir``; returns the network file the map service serves."""
    from giveway.sim.scenarios import build  # the simulator is only needed when a scenario is

    workdir = Path(workdir)
    scenario = build(name, workdir / "build", seed)
    net = workdir / "map.net.xml"
    shutil.copyfile(scenario.net, net)
    (workdir / "scenario.json").write_text(
        json.dumps(
            {
                "name": scenario.name,
                "net": str(net),
                "routes": str(scenario.routes),
                "ego_id": scenario.ego_id,
                "episode_seed": scenario.episode_seed,
            },
            indent=2,
        )
    )
    return net
