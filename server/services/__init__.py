"""The one service layer shared by the CLI, the REST API and the web studio."""

from server.services.common import Page
from server.services.facade import Services

__all__ = ["Page", "Services"]
