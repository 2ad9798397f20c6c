"""``giveway map serve|inspect|route``: serve a map over Zenoh, look at a map, route on it."""

import argparse
import json
import sys

from giveway.runtime.cli_args import add_params_arguments, add_runtime_arguments, runtime_from_args
from giveway.runtime.params import ParamsError, load_params
from giveway.services.map.params import DEFAULT_PARAMS, MapParams

EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="map_command", metavar="SUBCOMMAND", required=True)

    serve = sub.add_parser("serve", help="publish the map (latched) and answer route / nearest-lane queries")
    _map_arguments(serve)
    add_runtime_arguments(serve)

    inspect = sub.add_parser("inspect", help="load a map and print what it holds")
    _map_arguments(inspect)
    inspect.add_argument("--json", action="store_true", help="print one JSON document")
    inspect.add_argument("--png", metavar="OUT.png", help="draw lanes and stop lines into this PNG")

    route = sub.add_parser("route", help="print the shortest lane sequence between two lanes")
    _map_arguments(route)
    route.add_argument("--from-lane", required=True)
    route.add_argument("--to-lane", required=True)
    route.add_argument("--json", action="store_true", help="print the EgoRoute as JSON")


def _map_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("map_file", metavar="MAP_FILE", help="Lanelet2 .osm, SUMO .net.xml or native .yaml map")
    p.add_argument("--origin", metavar="LAT,LON", help="Lanelet2 projector origin [deg] (default: from the file)")
    add_params_arguments(p, str(DEFAULT_PARAMS))


def run(args: argparse.Namespace) -> int:
    from giveway.services.map.loader import load_map
    from giveway.services.map.model import MapLoadError
    from giveway.services.map.routing import RouteError

    try:
        params = _params(args)
        model = load_map(args.map_file, params)
        if args.map_command == "inspect":
            return _inspect(model, args)
        if args.map_command == "route":
            return _route(model, params, args)
    except (MapLoadError, ParamsError, RouteError) as exc:
        print(f"giveway map: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from giveway.services.map.node import MapNode

    MapNode(model, params, runtime_from_args(args)).run()
    return 0


def _params(args: argparse.Namespace) -> MapParams:
    params = load_params(MapParams, args.params, args.overrides)
    if args.origin is None:
        return params
    try:
        lat, lon = (float(v) for v in args.origin.split(","))
    except ValueError:
        raise ParamsError(f"--origin {args.origin!r} must be LAT,LON in degrees, e.g. 49.0,8.4") from None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ParamsError(f"--origin {args.origin!r} is not a latitude in [-90, 90] and longitude in [-180, 180]")
    return params.model_copy(update={"lanelet2_origin": (lat, lon)})


def _inspect(model, args: argparse.Namespace) -> int:
    if args.png:
        from giveway.services.map.draw import draw_map

        try:
            draw_map(model, args.png)
        except OSError as exc:
            print(f"giveway map: error: cannot write {args.png}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    summary = model.summary()
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    counts = ", ".join(f"{k} {v}" for k, v in summary["stop_lines"].items())
    print(f"{summary['map_id']} ({summary['format']}): {summary['lanes']} lanes "
          f"({summary['junction_lanes']} in junctions); stop lines: {counts}")
    for s in summary["yield_stop_lines"]:
        print(f"  yield {s['id']}: lane {s['lane']} from {s['source']}")
    for w in summary["warnings"]:
        print(f"  warning: {w}")
    print(f"  content hash {summary['content_hash']}")
    if args.png:
        print(f"  drawn to {args.png}")
    return 0


def _route(model, params: MapParams, args: argparse.Namespace) -> int:
    from giveway.services.map.routing import ego_route, route_lanes

    lanes = route_lanes(model, args.from_lane, args.to_lane, params.routing)
    if args.json:
        print(ego_route(model, lanes).model_dump_json())
    else:
        print(" ".join(lanes))
    return 0
