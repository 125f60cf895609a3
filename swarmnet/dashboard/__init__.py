"""The live swarm dashboard: what the bus says (``monitor``) and how it is drawn (``view``).

``monitor.SwarmMonitor`` subscribes to a run and keeps what a ``snapshot.Snapshot`` shows
(``radio_stats`` reads the radio's counters); ``view.render`` draws a snapshot (pure);
``map.draw_map`` is its top-down map; ``live.DashboardLive`` and ``live.run_dashboard`` refresh
it on a terminal. ``swarm run`` (the launcher) and ``swarm dash`` (``cli.dashboard``) both use
``live``.
"""
