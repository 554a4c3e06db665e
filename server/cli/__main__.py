"""``python -m server.cli``: the server's commands (``serve`` runs the API only; ``liveline`` adds the studio)."""

import sys

from server.cli import main

sys.exit(main())
