"""Write the golden payload of every schema that has none yet (never overwrites)."""

import sys
from pathlib import Path

from giveway.schemas.envelope import encode
from giveway.schemas.samples import versioned_samples


def main() -> int:
    folder = Path(__file__).parent / "golden"
    for (name, major), message in versioned_samples().items():
        path = folder / f"v{major}" / f"{name}.msgpack"
        if path.exists():
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(encode(message, seq=41, source="golden", stamp=12.5))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
