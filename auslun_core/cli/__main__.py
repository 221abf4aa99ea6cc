"""``python -m auslun_core.cli``: the ``auslun`` command."""

import sys

from auslun_core.cli import main

sys.exit(main())
