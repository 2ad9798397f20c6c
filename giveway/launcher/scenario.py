"""Build a scenario's SUMO network once, where the map service can read it.

In containers a one-shot job runs ``giveway up --prepare-scenario DIR`` before the
map service and the bridge start; both then read ``DIR/map.net.xml``.
"""

import json
import shutil
from pathlib import Path


class ScenarioError(RuntimeError):
    """The scenario could not be built; the message says why in one line."""


def prepare(workdir: str | Path, name: str, seed: int) -> Path:
    """Build ``name`` under ``workdir``; returns the network file the map service serves.
    Raises ScenarioError (a missing netconvert, an unknown scenario) with the reason."""
    from giveway.sim.scenarios import build  # the simulator is only needed when a scenario is

    workdir = Path(workdir)
    try:
        scenario = build(name, workdir / "build", seed)
    except (RuntimeError, KeyError) as exc:
        raise ScenarioError(f"scenario {name}: {exc.args[0] if exc.args else exc}") from None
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
