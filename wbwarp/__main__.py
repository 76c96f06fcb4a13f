"""``python -m wbwarp``: the ``wbwarp`` command (:func:`wbwarp.cli.main.main`)."""

import sys

from .cli.main import main

sys.exit(main())
