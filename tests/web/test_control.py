"""Control ownership: one operator at a time, release by the holder only, a disconnect frees control."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from web.control import ControlLock


def test_first_taker_holds_and_others_are_refused():
    lock = ControlLock()
    assert lock.take(1)
    assert not lock.take(2)
    assert lock.holder == 1
    assert lock.is_holder(1) and not lock.is_holder(2) and not lock.is_holder(None)


def test_only_the_holder_releases():
    lock = ControlLock()
    lock.take(1)
    assert not lock.release(2)
    assert lock.holder == 1
    assert lock.release(1)
    assert lock.holder is None
    assert lock.take(2)


def test_disconnect_of_the_operator_frees_control_and_watchers_do_not():
    lock = ControlLock()
    lock.take(1)
    lock.drop_client(2)
    assert lock.holder == 1
    lock.drop_client(1)
    assert lock.holder is None


def test_listeners_see_every_change_of_holder():
    lock = ControlLock()
    seen: list[int | None] = []
    lock.on_change(seen.append)
    lock.take(3)
    lock.take(4)  # refused: no change
    lock.release(4)  # not the holder: no change
    lock.drop_client(3)
    assert seen == [3, None]


@given(st.lists(st.tuples(st.sampled_from(["take", "release", "drop"]), st.integers(0, 3)), max_size=40))
def test_holder_is_always_the_last_successful_taker(ops):
    lock = ControlLock()
    expected: int | None = None
    for op, client in ops:
        if op == "take":
            ok = lock.take(client)
            if expected is None:
                expected = client
            assert ok == (expected == client)
        else:
            (lock.release if op == "release" else lock.drop_client)(client)
            if expected == client:
                expected = None
        assert lock.holder == expected
