"""``python -m cli`` is ``swarm``.

The process ends with ``os._exit`` once ``main`` has returned and the output is flushed: every
file and Zenoh session is closed explicitly by then, and measured under ``swarm run`` after a
router restart, the interpreter's own finalization (Zenoh's runtime threads) could take over
2 s, so the launcher's end grace ran out and the child ended with -15 instead of its code.
"""

import logging
import os
import sys

from cli.main import main

code = main()
logging.shutdown()
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
