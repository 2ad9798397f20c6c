"""Committed payloads of every schema must still decode: old data is never broken."""

from importlib import resources

import pytest

from giveway.schemas import SchemaError, decode_envelope
from giveway.schemas.registry import VERSIONS
from giveway.schemas.samples import golden_bytes, versioned_samples


@pytest.mark.parametrize("major", sorted({m for _, m in VERSIONS}))
def test_a_golden_payload_exists_for_every_schema(major):
    folder = resources.files("giveway.schemas") / "golden" / f"v{major}"
    names = {p.name.removesuffix(".msgpack") for p in folder.iterdir() if p.name.endswith(".msgpack")}
    assert names == {n for n, m in VERSIONS if m == major}


@pytest.mark.parametrize(("name", "major"), sorted(VERSIONS))
def test_golden_payload_decodes_to_the_sample(name, major):
    env = decode_envelope(golden_bytes(name, major), VERSIONS[name, major][0])
    assert env.schema == name and env.major == major and env.seq == 41 and env.source == "golden"
    assert env.message == versioned_samples()[name, major]


@pytest.mark.parametrize(("payload", "reader"), [(1, 2), (2, 1)])
def test_golden_payload_of_one_major_is_refused_by_a_reader_of_the_other(payload, reader):
    with pytest.raises(SchemaError) as info:
        decode_envelope(golden_bytes("PredictedObjects", payload), VERSIONS["PredictedObjects", reader][0])
    assert info.value.field == "<envelope>.version"
    assert f"major version {payload} of PredictedObjects" in info.value.problem
    assert f"only v{reader}" in info.value.problem
