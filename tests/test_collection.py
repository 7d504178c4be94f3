"""collection_paused (tribots/core/collection.py): collection off and start-up frozen for a
block, then exactly as it was, also when the block raises."""

import gc

import pytest

from tribots.core.collection import collection_paused


@pytest.mark.parametrize("was_on", [True, False])
def test_off_and_frozen_inside_then_as_it_was(was_on):
    (gc.enable if was_on else gc.disable)()
    try:
        with collection_paused():
            assert not gc.isenabled() and gc.get_freeze_count() > 0
        assert gc.isenabled() == was_on and gc.get_freeze_count() == 0
        with pytest.raises(RuntimeError), collection_paused():
            raise RuntimeError("a loop that fails")
        assert gc.isenabled() == was_on and gc.get_freeze_count() == 0
    finally:
        gc.enable()


def test_not_enabled_leaves_collection_alone():
    with collection_paused(False):
        assert gc.isenabled() and gc.get_freeze_count() == 0


def test_collect_first_collects_everything_before_freezing():
    seen: list[int] = []

    def note(phase: str, info: dict) -> None:
        if phase == "start":
            seen.append(info["generation"])

    gc.callbacks.append(note)
    try:
        with collection_paused(collect_first=True):
            assert seen == [2]
        with collection_paused():
            pass
        assert seen == [2]
    finally:
        gc.callbacks.remove(note)
