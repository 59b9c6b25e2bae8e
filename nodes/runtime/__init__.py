"""The depthpuppet node runtime: nodes as processes, ZeroMQ pub/sub, discovery by topic name.

See ``node.py`` (the Node base), ``transport.py`` (sockets, queue policies, latching, exposure),
``discovery.py`` (how subscribers find publishers), ``launch.py`` (YAML launch files).
"""

from nodes.errors import UserError
from .node import Node
from .params import Parameter
from .transport import Publisher, Subscription

__all__ = ["Node", "Parameter", "Publisher", "Subscription", "UserError"]
