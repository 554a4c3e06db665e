"""Domain workflows over ``sim`` and ``learning``: probe, generate, train, insert, the paper reproduction.

No database and no web here: the service layer (``server.services``), the CLI and the studio call these
functions and store what they return.
"""
