"""A real peer process for the foundation test: publishes every stream's sample.

Latched streams (map, route) are published once; the others every 50 ms with a
rising stamp, until SIGTERM. Argument: the router endpoint.
"""

import sys

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import STREAMS
from giveway.schemas.samples import samples


def main() -> None:
    node = Node("sample_publisher", RuntimeConfig(connect=[sys.argv[1]], diagnostics_period=0.2))
    by_schema = samples()
    publishers = {path: node.publisher(path) for path in STREAMS if path != "diagnostics"}
    for pub in publishers.values():
        if pub.stream.latched:
            pub.put(by_schema[pub.stream.schema])
    print("latched published", flush=True)

    def tick() -> None:
        for pub in publishers.values():
            if not pub.stream.latched:
                pub.put(by_schema[pub.stream.schema])

    node.every(0.05, tick)
    node.run()


if __name__ == "__main__":
    main()
