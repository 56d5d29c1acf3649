"""``python -m granarch``: the ``granarch`` command line."""

from .cli.main import entry

entry()
