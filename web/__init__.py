"""LiveLine browser studio (viser): ``Studio(services, host=, port=).start()`` / ``.stop()``.

``web.Studio`` loads viser and the cell on first use (PEP 562 ``__getattr__``), so that ``liveline``
(``web.cli``) starts without them; the server never imports this package (``web.cli`` composes the
``liveline`` command from the server's CLI and the studio).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from web.studio import Studio

__all__ = ["Studio"]


def __getattr__(name: str) -> Any:
    if name == "Studio":
        from web.studio import Studio

        return Studio
    raise AttributeError(f"module 'web' has no attribute {name!r}")
