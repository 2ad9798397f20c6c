"""Committed payloads of every schema must still decode: old data is never broken."""

from importlib import resources

import pytest

from giveway.schemas import decode_envelope
from giveway.schemas.registry import MODELS
from giveway.schemas.samples import golden_bytes, samples


def test_a_golden_payload_exists_for_every_schema():
    folder = resources.files("giveway.schemas") / "golden" / "v1"
    names = {p.name.removesuffix(".msgpack") for p in folder.iterdir() if p.name.endswith(".msgpack")}
    assert names == set(MODELS)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_golden_payload_decodes_to_the_sample(name):
    env = decode_envelope(golden_bytes(name), MODELS[name][0])
    assert env.schema == name and env.seq == 41 and env.source == "golden"
    assert env.message == samples()[name]
