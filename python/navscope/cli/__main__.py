"""``python -m navscope.cli``: the ``navscope`` command."""

from navscope.cli import main

if __name__ == "__main__":
    main()
