"""``python -m app.cli``: the ``lcn`` command."""

import sys

from app.cli import main

sys.exit(main())
