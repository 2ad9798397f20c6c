"""Key expressions: versioned, per vehicle, and their intersections checked by Zenoh itself."""

import pytest
import zenoh

from giveway.schemas import STREAM_VERSIONS, STREAMS, KeySpace

KEYS = KeySpace("car-1")
STREAM_KEYS = [KEYS.stream(s) for p, v in STREAM_VERSIONS.items() if p != "diagnostics" for s in v.values()] + [
    KEYS.diagnostics("fsm")
]
V1_KEYS = [k for k in STREAM_KEYS if k.endswith("/@v1")]


def test_layout_carries_vehicle_and_major_version():
    assert KEYS.stream("decision/yield") == "giveway/car-1/decision/yield/@v1"
    assert KEYS.diagnostics("map") == "giveway/car-1/diagnostics/map/@v1"


def test_a_path_names_the_pipelines_version_and_older_majors_keep_their_key():
    assert STREAMS["prediction/objects"].major == 3
    assert KEYS.stream("prediction/objects") == "giveway/car-1/prediction/objects/@v3"
    assert KEYS.stream("prediction/objects", 1) == "giveway/car-1/prediction/objects/@v1"
    assert KEYS.stream("prediction/objects", 2) == "giveway/car-1/prediction/objects/@v2"
    assert KEYS.stream("prediction/objects", 3) == KEYS.stream("prediction/objects")
    with pytest.raises(KeyError, match="no major version 4"):
        KEYS.stream("prediction/objects", 4)


def test_the_prediction_versions_never_reach_each_others_consumers():
    v1, v2, v3 = (zenoh.KeyExpr(KEYS.stream("prediction/objects", major)) for major in (1, 2, 3))
    assert not v1.intersects(v2) and not v2.intersects(v3) and not v1.intersects(v3)
    assert zenoh.KeyExpr(KEYS.all_streams(2)).includes(v2) and not zenoh.KeyExpr(KEYS.all_streams(2)).intersects(v1)


def test_keys_are_valid_zenoh_key_expressions():
    for key in STREAM_KEYS + [KEYS.all_streams(), KEYS.liveliness("map"), KEYS.all_liveliness()]:
        zenoh.KeyExpr(key)


def test_one_recorder_key_covers_every_v1_stream_of_the_vehicle():
    recorder = zenoh.KeyExpr(KEYS.all_streams(1))
    assert len(V1_KEYS) == len(STREAM_VERSIONS) and all(recorder.includes(zenoh.KeyExpr(k)) for k in V1_KEYS)


def test_versions_never_match_each_other():
    v1 = zenoh.KeyExpr(KEYS.stream("ego/state"))
    v2 = zenoh.KeyExpr(KEYS.stream("ego/state").replace("@v1", "@v2"))
    assert not v1.intersects(v2)
    assert not zenoh.KeyExpr(KEYS.all_streams(2)).intersects(v1)


def test_plain_wildcards_do_not_reach_into_versioned_streams():
    # The @v1 chunk is verbatim: `**` alone must not pull v1 data into a consumer of another version.
    assert not zenoh.KeyExpr("giveway/car-1/**").intersects(zenoh.KeyExpr(KEYS.stream("ego/state")))


def test_vehicles_are_isolated():
    other = KeySpace("car-2")
    assert not zenoh.KeyExpr(KEYS.all_streams()).intersects(zenoh.KeyExpr(other.stream("ego/state")))


def test_diagnostics_wildcard_covers_every_service_only():
    all_diag = zenoh.KeyExpr(KEYS.all_diagnostics())
    assert all_diag.includes(zenoh.KeyExpr(KEYS.diagnostics("prediction")))
    assert not all_diag.intersects(zenoh.KeyExpr(KEYS.stream("ego/state")))


def test_liveliness_is_outside_the_versioned_streams():
    assert not zenoh.KeyExpr(KEYS.all_streams()).intersects(zenoh.KeyExpr(KEYS.liveliness("map")))
    assert zenoh.KeyExpr(KEYS.all_liveliness()).includes(zenoh.KeyExpr(KEYS.liveliness("map")))


@pytest.mark.parametrize("bad", ["", "a/b", "x*", "@v1", "has space"])
def test_bad_vehicle_ids_are_refused(bad):
    with pytest.raises(ValueError):
        KeySpace(bad)
