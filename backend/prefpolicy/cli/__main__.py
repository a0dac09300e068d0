"""``python -m prefpolicy.cli``, as the console script ``prefpolicy``."""

from .main import main

main()
