"""The depthpuppet node runtime: nodes as processes, ZeroMQ pub/sub, discovery by topic name.

See ``node.py`` (the Node base), ``transport.py`` (sockets, queue policies, latching, exposure),
``discovery.py`` (how subscribers find publishers), ``flow.py`` (credit window and drain for lossless runs), ``launch.py`` (YAML launch files).
"""

from nodes.errors import UserError
from .flow import CreditWindow, DeliveryMonitor
from .node import DIAGNOSTICS_TOPIC, Node
from .params import Parameter
from .transport import Publisher, Subscription

__all__ = ["CreditWindow", "DeliveryMonitor", "DIAGNOSTICS_TOPIC", "Node", "Parameter", "Publisher", "Subscription", "UserError"]
