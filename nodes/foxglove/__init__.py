"""Foxglove: the ``foxglove`` node (a Foxglove WebSocket server publishing the graph with Foxglove's
own schemas) and ``bag export --foxglove``; ``conversion`` holds the message mapping for both."""
