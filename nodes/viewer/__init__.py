"""The viewer's library: the Open3D scene (:mod:`.scene`, :mod:`.window`), the render process
(:mod:`.worker`) and what it writes to disk (:mod:`.output`). The node is ``nodes/viewer/node.py``."""
