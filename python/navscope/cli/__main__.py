"""``python -m navscope.cli``: the ``navscope`` command."""

from navscope.cli import main

main()
