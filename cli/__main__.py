"""``python -m cli`` is ``swarm``.

The process ends with ``os._exit`` once ``main`` has returned and the output is flushed
(``cli.main.end_process``, as the installed ``swarm`` script ends): every file and Zenoh
session is closed explicitly by then, and measured under ``swarm run`` after a router restart,
the interpreter's own finalization (Zenoh's runtime threads) could take over 2 s, so the
launcher's end grace ran out and the child ended with -15 instead of its code; after a
``swarm sim`` with numba loaded it takes 0.2-0.4 s.
"""

from cli.main import end_process, main

end_process(main())
