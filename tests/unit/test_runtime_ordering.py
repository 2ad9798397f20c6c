"""Seq order per producer session: no single message can lock a stream."""

import pytest

from giveway.runtime.ordering import SeqOrder
from giveway.schemas import SchemaError, decode_envelope, encode
from giveway.schemas.samples import golden_bytes, samples


def test_order_holds_within_a_session_and_rejects_duplicates_and_old_ones() -> None:
    order = SeqOrder()
    assert order.check("sim_bridge", "a", 10) is None
    assert order.check("sim_bridge", "a", 11) is None
    assert "(duplicate)" in order.check("sim_bridge", "a", 11)
    assert "out of order; 1 of 3" in order.check("sim_bridge", "a", 9)
    assert order.check("sim_bridge", "a", 12) is None


def test_a_stray_high_seq_of_another_session_moves_nothing() -> None:
    order = SeqOrder()
    assert order.check("sim_bridge", "real", 100) is None
    assert order.check("sim_bridge", None, 2**62) is None  # a sessionless stray
    assert order.check("sim_bridge", "forged", 2**62) is None  # a stray of its own session
    assert all(order.check("sim_bridge", "real", seq) is None for seq in range(101, 120))


def test_a_stray_high_seq_in_the_same_session_holds_the_stream_for_confirm_messages_only() -> None:
    order = SeqOrder(confirm=3)
    assert order.check("sim_bridge", "real", 100) is None
    assert order.check("sim_bridge", "real", 2**62) is None  # copied the real session
    assert order.check("sim_bridge", "real", 101) is not None
    assert order.check("sim_bridge", "real", 102) is not None
    assert order.check("sim_bridge", "real", 103) is None  # the third in order: a new count
    assert order.restarts == 1
    assert all(order.check("sim_bridge", "real", seq) is None for seq in range(104, 110))


def test_old_messages_between_current_ones_never_add_up_to_a_new_count() -> None:
    order = SeqOrder(confirm=3)
    assert order.check("s", None, 1000) is None
    for current in range(1001, 1010):
        assert order.check("s", None, 5) is not None  # the same old one, again and again
        assert order.check("s", None, current) is None
    assert order.check("s", None, 7) is not None
    assert order.check("s", None, 6) is not None  # not above the one before: the run starts over
    assert order.check("s", None, 8) is not None
    assert order.restarts == 0


def test_a_producer_restarted_with_a_lower_seq_is_taken_at_once_with_a_new_session() -> None:
    order = SeqOrder()
    assert order.check("prediction", "before", 10**12) is None
    assert order.check("prediction", "after", 1) is None  # its clock stepped back
    assert order.check("prediction", "after", 2) is None


def test_the_book_is_bounded() -> None:
    order = SeqOrder(capacity=4)
    assert order.check("s", "real", 50) is None
    for i in range(100):
        order.check(f"stray{i}", str(i), 2**62)
    assert len(order._counts) == 4
    # the real session was forgotten: its next message starts a count again, never locked
    assert order.check("s", "real", 51) is None


def test_the_envelope_carries_a_session_and_old_payloads_decode_without_one() -> None:
    msg = samples()["EgoState"]
    env = decode_envelope(encode(msg, seq=3, source="sim_bridge", session="ab12"))
    assert env.session == "ab12" and env.seq == 3
    assert decode_envelope(encode(msg, seq=3, source="sim_bridge")).session is None
    assert decode_envelope(golden_bytes("EgoState", 1)).session is None
    for bad in ("", 7, "x" * 65):
        with pytest.raises(SchemaError) as info:
            decode_envelope(encode(msg, seq=3, source="s", session=bad))  # type: ignore[arg-type]
        assert info.value.field == "<envelope>.session"
