"""What a browser may change in the studio: a gate where viser dispatches client messages.

viser applies a ``GuiUpdateMessage`` from any client to any GUI handle, with any property name (an unknown
name trips an assertion, ``{"removed": true}`` kills the control for every browser), and only afterwards
runs the callbacks in which the studio checked who operates. :class:`GuiGate` decides each message on the
event loop, before viser applies it, and so in the order the messages arrived:

- shared controls (``server.gui``) take updates only from the control holder, except the controls
  registered with :meth:`GuiGate.allow_watchers`; a refused change is sent back to the sender's browser
  so its widget shows the real value again, and ``on_refused`` tells that browser why;
- every update, from anyone, may carry only the ``value`` property, and the value must fit the control
  (an option of a dropdown or button group, inside a number's or slider's range);
- other interactive messages (button holds, command-palette hotkeys, forms, uploads, scene drags and
  clicks) are the holder's only, and an upload only to an upload button; share-URL requests are refused for everyone (the studio stays local);
  camera and render messages are each browser's own and pass.

Per-browser controls (``client.gui``, e.g. the "Take control" button) reach only their own browser and
keep working for watchers, with the same ``value``-only rule.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Awaitable, Callable
from typing import Any

import viser
from viser import _messages

logger = logging.getLogger(__name__)

#: The one GUI property a browser may change.
CLIENT_PROPERTIES = frozenset({"value"})
#: Messages that are each browser's own business (its camera, a render it was asked for).
_PER_BROWSER = (_messages.ViewerCameraMessage, _messages.GetRenderResponseMessage)
#: Messages no browser may send: a public share URL would expose the studio.
_NEVER = (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect)

#: Refused messages that were a deliberate act (told "view only"); others (pointer, drag) drop silently.
_TOLD = (_messages.GuiButtonHoldMessage, _messages.CommandTriggerMessage, _messages.GuiFormSubmitMessage)

Dispatch = Callable[[int, Any], Awaitable[None]]


class GuiGate:
    """Gates the client messages of one ``viser.ViserServer`` by control ownership.

    Args:
        server: the viser server, gated from construction on (install before any browser acts).
        is_holder: ``is_holder(client_id)`` is True for the browser that holds control.
        on_refused: called as ``on_refused(client_id)`` (on the event loop) after a holder-only message
            from another browser was dropped.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        is_holder: Callable[[int], bool],
        on_refused: Callable[[int], object] | None = None,
    ) -> None:
        self._server = server
        self._is_holder = is_holder
        self._on_refused = on_refused
        self._watcher_uuids: set[str] = set()
        websock: Any = server._websock_server  # viser has no public hook for inbound messages
        websock._handle_incoming_message = self._gated(websock._handle_incoming_message, shared=True)
        websock.on_client_connect(self._gate_connection)

    def allow_watchers(self, *handles: Any) -> None:
        """Let every browser change these shared controls' ``value`` (views such as a replay scrubber)."""
        self._watcher_uuids.update(handle._impl.uuid for handle in handles)

    async def _gate_connection(self, connection: Any) -> None:
        # The connection dispatches the messages of its own browser to that browser's client.gui.
        connection._handle_incoming_message = self._gated(connection._handle_incoming_message, shared=False)

    def _gated(self, inner: Dispatch, *, shared: bool) -> Dispatch:
        async def dispatch(client_id: int, message: Any) -> None:
            allowed = self.decide(client_id, message, shared=shared)
            if allowed is not None:
                await inner(client_id, allowed)

        return dispatch

    def decide(self, client_id: int, message: Any, *, shared: bool = True) -> Any | None:
        """The message to dispatch (possibly reduced to its ``value``), or None to drop it."""
        if isinstance(message, _NEVER):
            return None
        if isinstance(message, _PER_BROWSER):
            return message
        if isinstance(message, _messages.GuiUpdateMessage):
            return self._decide_update(client_id, message, shared=shared)
        if isinstance(message, _messages.FileTransferStartUpload) and not isinstance(
            self._handle(client_id, message.source_component_uuid, shared=shared), viser.GuiUploadButtonHandle
        ):
            return None  # viser would store the upload as the value of whatever control the uuid names
        if not shared or self._is_holder(client_id):
            return message
        if isinstance(message, _TOLD):
            self._refused(client_id)
        return None

    def _decide_update(self, client_id: int, message: Any, *, shared: bool) -> Any | None:
        updates = {k: v for k, v in message.updates.items() if k in CLIENT_PROPERTIES}
        if set(message.updates) - CLIENT_PROPERTIES:
            logger.warning(
                "dropped GUI properties %s from client %s", sorted(set(message.updates) - CLIENT_PROPERTIES), client_id
            )
        if not updates:
            return None
        handle = self._handle(client_id, message.uuid, shared=shared)
        if handle is None:
            return None
        if shared and not self._is_holder(client_id) and message.uuid not in self._watcher_uuids:
            self._resync(client_id, handle)
            self._refused(client_id)
            return None
        if not value_fits(handle, updates["value"]):
            self._resync(client_id, handle)
            return None
        return _messages.GuiUpdateMessage(uuid=message.uuid, updates=updates)

    def _handle(self, client_id: int, uuid: str, *, shared: bool) -> Any | None:
        if shared:
            return self._server.gui._gui_input_handle_from_uuid.get(uuid)
        client = self._server.get_clients().get(client_id)
        return None if client is None else client.gui._gui_input_handle_from_uuid.get(uuid)

    def _resync(self, client_id: int, handle: Any) -> None:
        """Send the control's real value to the browser whose change was dropped."""
        client = self._server.get_clients().get(client_id)
        if client is None or getattr(handle._impl, "is_button", False):
            return
        client._websock_connection.queue_message(
            _messages.GuiUpdateMessage(uuid=handle._impl.uuid, updates={"value": handle.value})
        )

    def _refused(self, client_id: int) -> None:
        if self._on_refused is not None:
            self._on_refused(client_id)


def value_fits(handle: Any, value: Any) -> bool:
    """True if ``value`` is one the control could show: an option, a number in range, the right shape."""
    current = handle._impl.value
    if isinstance(handle, (viser.GuiDropdownHandle, viser.GuiButtonGroupHandle)):
        fits = value in handle.options
    elif getattr(handle._impl, "is_button", False) or isinstance(current, bool):
        fits = isinstance(value, bool)
    elif isinstance(current, (int, float)):
        fits = _number_fits(handle, value)
    elif isinstance(current, tuple):
        fits = isinstance(value, (list, tuple)) and len(value) == len(current)
    elif isinstance(current, str):
        fits = isinstance(value, str)
    else:
        fits = True
    return fits


def _number_fits(handle: Any, value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    low, high = getattr(handle, "min", None), getattr(handle, "max", None)
    return (low is None or value >= low) and (high is None or value <= high)
