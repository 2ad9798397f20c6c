"""zenoh_config: what every service's session gets whatever its Zenoh file says."""

import json
from pathlib import Path

import pytest

from giveway.runtime import RuntimeConfig, zenoh_config


@pytest.mark.parametrize("file_text", [None, "{transport: {shared_memory: {enabled: true}}}"])
def test_shared_memory_is_off(tmp_path: Path, file_text: str | None) -> None:
    # a receiver keeps the shared memory of every sender it met mapped until it exits itself
    # (tests/integration/test_shared_memory.py)
    path = None
    if file_text is not None:
        path = tmp_path / "zenoh.json5"
        path.write_text(file_text)
    cfg = zenoh_config(RuntimeConfig(zenoh_file=path))
    assert json.loads(cfg.get_json("transport/shared_memory/enabled")) is False
