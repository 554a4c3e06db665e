"""The GUI gate: a watcher's crafted messages change nothing; the operator changes only values that fit.

Raw websocket clients (``tests.web.raw_client``) send what a hostile or buggy page could send. Each
dropped message is followed by one the gate lets through (a watcher-usable slider), so waiting for the
slider proves the dropped message was processed before the assertions run.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from viser import _messages

from tests.wait import wait_until
from tests.web.raw_client import RawClient
from web.gui_gate import value_fits


@pytest.fixture(scope="module")
def studio(tmp_path_factory) -> Iterator:
    from tests.web.support import make_services
    from web.studio import Studio

    services = make_services(tmp_path_factory.mktemp("gate"))
    studio = Studio(services, host="127.0.0.1", port=0, take_duration_s=1.0, countdown_s=0.2).start()
    yield studio
    studio.stop()
    services.close()


def join(studio) -> tuple[RawClient, int]:
    """A registered raw client and its viser client id."""
    before = set(studio.server.get_clients())
    client = RawClient(studio.server.get_port(), origin=f"http://127.0.0.1:{studio.server.get_port()}")
    client.announce()
    new = wait_until(lambda: set(studio.server.get_clients()) - before, timeout_s=30, what="the client to register")
    return client, next(iter(new))


class Sentinel:
    """Moves the watcher-usable membership slider and waits until the studio saw it."""

    def __init__(self, studio) -> None:
        self.slider = studio.train.mf_label

    def flush(self, client: RawClient) -> None:
        target = 8 if self.slider.value != 8 else 9
        client.update(self.slider, value=target)
        wait_until(lambda: self.slider.value == target, timeout_s=30, what="the sentinel update")


@pytest.fixture
def watcher(studio) -> Iterator[tuple[RawClient, int]]:
    client, client_id = join(studio)
    yield client, client_id
    client.close()
    wait_until(lambda: client_id not in studio.server.get_clients(), timeout_s=30, what="the watcher to leave")


def test_a_watcher_cannot_remove_relabel_or_break_a_control(studio, watcher):
    client, _ = watcher
    record = studio.probe.record_button
    client.update(record, removed=True)
    client.update(record, label="pwned", disabled=True)
    client.update(record, no_such_property=1)
    Sentinel(studio).flush(client)
    assert not record._impl.removed and record.label == "Record case" and not record.disabled


def test_a_watcher_cannot_change_values_click_or_trigger_hotkeys(studio, watcher):
    client, _ = watcher
    probe = studio.probe
    line_before, case_before = probe.line_dropdown.value, probe.case_dropdown.value
    client.update(probe.line_dropdown, value="B")
    client.update(probe.case_dropdown, value=probe.case_dropdown.options[5])
    client.update(probe.record_button, value=True)
    client.update(studio.train.train_button, value=True)
    client.update(studio.autonomous.run_button, value=True)
    for command in studio.server.gui._command_handle_from_uuid.values():
        client.send(_messages.CommandTriggerMessage(uuid=command._impl.uuid))
    client.send(_messages.ShareUrlRequest())
    Sentinel(studio).flush(client)
    assert (probe.line_dropdown.value, probe.case_dropdown.value) == (line_before, case_before)
    assert probe.take is None and studio.train.training_job_id is None and studio.autonomous.task is None
    assert probe.operator.direction == (0, 0)
    assert studio.server._share_tunnel is None


def test_the_operator_changes_values_but_nothing_else(studio, watcher):
    client, client_id = watcher
    lock = studio.context.control.lock
    assert lock.take(client_id)
    try:
        dropdown = studio.probe.line_dropdown
        client.update(dropdown, value="B")
        wait_until(lambda: dropdown.value == "B", timeout_s=30, what="the operator's change")
        client.update(dropdown, value="not-an-option")
        client.update(dropdown, removed=True)
        client.update(studio.train.epochs, value=10**9)
        client.send(
            _messages.FileTransferStartUpload(
                source_component_uuid=dropdown._impl.uuid,
                transfer_uuid="t1",
                filename="x.bin",
                mime_type="application/octet-stream",
                part_count=0,
                size_bytes=0,
            )
        )
        Sentinel(studio).flush(client)
        assert dropdown.value == "B" and not dropdown._impl.removed and studio.train.epochs.value == 100
    finally:
        lock.release(client_id)
        studio.probe.line_dropdown.value = "A"


def test_a_watcher_still_takes_control_with_its_own_button(studio, watcher):
    client, client_id = watcher
    lock = studio.context.control.lock
    _status, button = wait_until(
        lambda: studio.context.control._widgets.get(client_id), timeout_s=30, what="the watcher's control button"
    )
    client.update(button, value=True)
    wait_until(lambda: lock.holder == client_id, timeout_s=30, what="the watcher to take control")
    lock.release(client_id)


def test_load_line_and_the_dropdown_are_decided_under_the_holder(studio):
    """A watcher changing the line dropdown while the operator clicks "Load line" never wins."""
    operator, operator_id = join(studio)
    watcher, _ = join(studio)
    lock = studio.context.control.lock
    probe = studio.probe
    assert lock.take(operator_id)
    try:
        for attempt in range(10):
            wanted = ("B", "OE-22sq")[attempt % 2]
            before = probe.line.name
            operator.update(probe.line_dropdown, value=wanted)
            watcher.update(probe.line_dropdown, value="OC-60sq")
            operator.update(probe.load_button, value=True)
            watcher.update(probe.line_dropdown, value="OC-60sq")
            loaded = wait_until(
                lambda b=before: probe.line.name if probe.line.name != b else None,
                timeout_s=60,
                what=f"load {attempt}",
            )
            assert loaded == wanted, f"attempt {attempt}: the watcher's line was loaded"
    finally:
        lock.release(operator_id)
        operator.close()
        watcher.close()


def test_values_must_fit_the_control(studio):
    train, probe = studio.train, studio.probe
    assert value_fits(train.epochs, 5) and not value_fits(train.epochs, 0) and not value_fits(train.epochs, 2001)
    assert not value_fits(train.learning_rate, float("nan")) and not value_fits(train.epochs, "5")
    assert not value_fits(train.epochs, True)
    assert value_fits(probe.line_dropdown, "B") and not value_fits(probe.line_dropdown, "<iframe>")
    assert value_fits(probe.record_button, True) and not value_fits(probe.record_button, "yes")
    assert value_fits(studio.autonomous.custom, [1.0, 2.0, 3.0]) and not value_fits(studio.autonomous.custom, [1.0])
