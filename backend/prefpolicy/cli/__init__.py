"""The ``prefpolicy`` command line: :mod:`.main` (the app and its commands), :mod:`.users`
(accounts), :mod:`.reproduce` (the paper's experiment) and :mod:`.common`."""

from .main import app, main

__all__ = ["app", "main"]
