"""LiveLine browser studio (viser) and the API landing page.

Public entry points: :class:`web.studio.Studio` (``Studio(services, host=, port=).start()`` / ``.stop()``)
and :func:`web.landing.render_landing`. They are imported lazily so that ``import web.landing`` (done by the
API) does not load viser and the cell.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Studio", "render_landing"]


def __getattr__(name: str) -> Any:
    if name == "Studio":
        from web.studio import Studio

        return Studio
    if name == "render_landing":
        from web.landing import render_landing

        return render_landing
    raise AttributeError(f"module 'web' has no attribute {name!r}")
