"""settle_gc: what one call exempts from the cyclic collector goes back to it at the next,
so state dropped in between (an old map in reference cycles) is freed."""

import gc
import weakref

from giveway.runtime.node import settle_gc


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_state_exempted_at_one_settle_and_dropped_since_is_freed_at_the_next():
    threshold = gc.get_threshold()
    try:
        old_map = _Cycle()
        gone = weakref.ref(old_map)
        settle_gc()
        assert gc.get_freeze_count() > 0  # exempted, alive
        del old_map  # a new map replaces it: only the collector can free a cycle
        assert gone() is not None
        settle_gc()
        assert gone() is None, "a cycle frozen by the earlier settle stayed in memory"
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
        gc.set_threshold(*threshold)
