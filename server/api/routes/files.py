"""File download responses with server-generated names."""

from __future__ import annotations

import re
from typing import Any

from fastapi import Response

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def download(content: bytes, *, filename: str, media_type: str) -> Response:
    """An attachment response; the name is built by the server from ids and sanitised anyway."""
    safe = _UNSAFE.sub("_", filename)[:120]
    return Response(
        content=content, media_type=media_type, headers={"Content-Disposition": f'attachment; filename="{safe}"'}
    )


#: OpenAPI description of a binary download response.
BINARY_RESPONSE: dict[int | str, dict[str, Any]] = {
    200: {"content": {"application/octet-stream": {}}, "description": "the file"}
}
