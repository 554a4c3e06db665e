"""A raw websocket client speaking viser's wire format, for the studio's security tests.

It connects like the viser page does (subprotocol ``viser-v<version>``), announces a camera so viser
registers it as a client, sends crafted messages and drains what the server sends (never parsed).
"""

from __future__ import annotations

import threading
from typing import Any

import msgspec
import viser
from viser import _messages
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = f"viser-v{viser.__version__}"


def encode(message: _messages.Message) -> bytes:
    """A client→server frame: the message's msgpack dict (with its ``type``)."""
    return msgspec.msgpack.encode(message.as_serializable_dict())


class RawClient:
    """One websocket connection to a studio.

    Raises ``websockets.exceptions.InvalidStatus`` from the constructor when the handshake is refused.
    """

    def __init__(self, port: int, *, origin: str | None = None, headers: dict[str, str] | None = None) -> None:
        self.ws: ClientConnection = connect(
            f"ws://127.0.0.1:{port}",
            origin=origin,  # type: ignore[arg-type]
            additional_headers=headers,
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            max_size=None,
            open_timeout=30,
        )
        self._drain = threading.Thread(target=self._drain_loop, daemon=True)
        self._drain.start()

    def _drain_loop(self) -> None:
        try:
            while True:
                self.ws.recv()
        except Exception:  # the connection closed: nothing more to drain
            return

    def announce(self) -> None:
        """Send the first camera message (viser lists a client from then on)."""
        self.send(
            _messages.ViewerCameraMessage(
                wxyz=(1.0, 0.0, 0.0, 0.0),
                position=(1.0, 0.0, 0.0),
                fov=1.0,
                near=0.01,
                far=100.0,
                image_height=600,
                image_width=800,
                look_at=(0.0, 0.0, 0.0),
                up_direction=(0.0, 0.0, 1.0),
            )
        )

    def send(self, message: _messages.Message) -> None:
        self.ws.send(encode(message))

    def update(self, handle: Any, **updates: Any) -> None:
        """A ``GuiUpdateMessage`` for ``handle`` with arbitrary property updates."""
        self.send(_messages.GuiUpdateMessage(uuid=handle._impl.uuid, updates=updates))

    def close(self) -> None:
        self.ws.close()
        self._drain.join(timeout=5)

    def __enter__(self) -> RawClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
