"""LiveLine browser studio (viser): ``Studio(services, host=, port=).start()`` / ``.stop()``.

Importing the package loads viser and the cell; the server never imports it (``web.cli`` composes the
``liveline`` command from the server's CLI and the studio).
"""

from web.studio import Studio

__all__ = ["Studio"]
