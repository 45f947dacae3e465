"""``python -m smoothpolicy`` is the ``smoothpolicy`` command."""

import sys

from smoothpolicy.cli import main

if __name__ == "__main__":
    sys.exit(main())
