"""The REST API: ``create_app(settings)``."""

from server.api.app import create_app

__all__ = ["create_app"]
