"""The operator's live dashboard: a read-only process that builds its view from the bus alone.

``state`` turns messages into what is shown (pure), ``view`` draws it with rich (pure),
``__main__`` is the process (``python -m coordinator.dashboard``).
"""
