"""Who may operate the cell: one operator holds control, every other browser watches.

:class:`ControlLock` is the pure ownership rule (thread-safe, no viser): a client takes control when
nobody holds it, gives it back with ``release`` and loses it when its browser disconnects.
:class:`ControlPanel` is its face in the studio: a per-browser "Take control" / "Release" button and a
status line, and :meth:`ControlPanel.allows` which every mutating GUI callback calls first so that a
watcher's click only produces a "view only" notification.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import viser

Listener = Callable[[int | None], None]


class ControlLock:
    """Exclusive operator ownership keyed by viser client id."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holder: int | None = None
        self._listeners: list[Listener] = []

    @property
    def holder(self) -> int | None:
        """Client id of the current operator, or ``None`` when nobody holds control."""
        return self._holder

    def is_holder(self, client_id: int | None) -> bool:
        return client_id is not None and client_id == self._holder

    def on_change(self, listener: Listener) -> None:
        """Call ``listener(new_holder)`` after every change of holder (outside the lock)."""
        self._listeners.append(listener)

    def take(self, client_id: int) -> bool:
        """Give control to ``client_id`` if nobody holds it; True if it holds control afterwards."""
        with self._lock:
            if self._holder is not None:
                return self._holder == client_id
            self._holder = client_id
        self._notify(client_id)
        return True

    def release(self, client_id: int) -> bool:
        """Give control back; only the holder can. True if control was released."""
        with self._lock:
            if self._holder != client_id:
                return False
            self._holder = None
        self._notify(None)
        return True

    def drop_client(self, client_id: int) -> None:
        """A browser disconnected: if it was the operator, control becomes free."""
        self.release(client_id)

    def _notify(self, holder: int | None) -> None:
        for listener in list(self._listeners):
            listener(holder)


class ControlPanel:
    """Per-browser control widgets inside a shared "Control" folder.

    Every browser sees its own button ("Take control" when free, "Release" when it is the operator,
    disabled while someone else operates) and a line telling who operates.
    """

    def __init__(self, server: viser.ViserServer, lock: ControlLock) -> None:
        self._server = server
        self._lock = lock
        self._widgets: dict[int, tuple[viser.GuiMarkdownHandle, viser.GuiButtonHandle]] = {}
        self._widgets_lock = threading.Lock()
        self._folder = server.gui.add_folder("Control", order=0)
        lock.on_change(lambda _holder: self.refresh())
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    @property
    def lock(self) -> ControlLock:
        return self._lock

    def allows(self, client: viser.ClientHandle | None) -> bool:
        """True if ``client`` is the operator; otherwise tell that browser it only watches."""
        if client is not None and self._lock.is_holder(client.client_id):
            return True
        if client is not None:
            client.add_notification(
                "View only",
                "Take control first: another operator or nobody holds it.",
                auto_close_seconds=3.0,
                color="yellow",
            )
        return False

    def _on_connect(self, client: viser.ClientHandle) -> None:
        with self._folder:
            status = client.gui.add_markdown("", order=0.1)
            button = client.gui.add_button("Take control", order=0.2)
        button.on_click(lambda event: self._toggle(event.client))
        with self._widgets_lock:
            self._widgets[client.client_id] = (status, button)
        self._refresh_client(client.client_id)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._widgets_lock:
            self._widgets.pop(client.client_id, None)
        self._lock.drop_client(client.client_id)

    def _toggle(self, client: viser.ClientHandle | None) -> None:
        if client is None:
            return
        if self._lock.is_holder(client.client_id):
            self._lock.release(client.client_id)
        elif not self._lock.take(client.client_id):
            client.add_notification(
                "Control is taken",
                f"Client {self._lock.holder} operates the cell.",
                auto_close_seconds=3.0,
                color="yellow",
            )

    def refresh(self) -> None:
        with self._widgets_lock:
            ids = list(self._widgets)
        for client_id in ids:
            self._refresh_client(client_id)

    def _refresh_client(self, client_id: int) -> None:
        with self._widgets_lock:
            widgets = self._widgets.get(client_id)
        if widgets is None:
            return
        status, button = widgets
        holder = self._lock.holder
        if holder == client_id:
            text, label, disabled = "**You operate the cell.**", "Release", False
        elif holder is None:
            text, label, disabled = "Nobody operates the cell. *Watching.*", "Take control", False
        else:
            text, label, disabled = f"**View only** — client {holder} operates the cell.", "Take control", True
        try:
            status.content = text
            button.label, button.disabled = label, disabled
        except RuntimeError:
            # The browser disconnected while we refreshed: its widgets are already gone.
            with self._widgets_lock:
                self._widgets.pop(client_id, None)
