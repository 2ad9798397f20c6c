"""Restart backoff of supervised processes."""

from giveway.launcher.supervisor import Backoff


def test_backoff_doubles_up_to_the_cap_and_resets_after_a_stable_run() -> None:
    b = Backoff(first=0.1, maximum=0.5, stable_after=10.0)
    delays = []
    current = None
    for _ in range(5):
        current = b.next(current, ran_for=0.2)
        delays.append(current)
    assert delays == [0.1, 0.2, 0.4, 0.5, 0.5]
    assert b.next(0.5, ran_for=10.0) == 0.1
