"""The ``hosm`` command: ros2-like verbs for machines without the ros2 CLI."""
