"""One entry point for every map format: ``load_map(path, params) -> MapModel``."""

from pathlib import Path

from giveway.services.map.model import MapLoadError, MapModel
from giveway.services.map.params import MapParams


def map_format(path: Path) -> str:
    name = path.name.lower()
    if name.endswith(".net.xml") or name.endswith(".net.xml.gz"):
        return "sumo"
    if name.endswith(".osm"):
        return "lanelet2"
    if name.endswith((".yaml", ".yml")):
        return "yaml"
    raise MapLoadError(f"{path}: unknown map format (expected .osm for Lanelet2, .net.xml for SUMO, .yaml)")


def load_map(path: str | Path, params: MapParams | None = None) -> MapModel:
    """Load a Lanelet2 OSM, SUMO network or YAML map; raises MapLoadError with one line."""
    path = Path(path)
    params = params or MapParams()
    fmt = map_format(path)
    if not path.exists():
        raise MapLoadError(f"map file {path} does not exist")
    if fmt == "sumo":
        from giveway.services.map.sumo_loader import load_sumo

        return load_sumo(path, params)
    if fmt == "lanelet2":
        from giveway.services.map.lanelet2_loader import load_lanelet2

        return load_lanelet2(path, params)
    from giveway.services.map.yaml_loader import load_yaml

    return load_yaml(path, params)
