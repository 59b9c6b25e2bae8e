"""The depth simulator (issue 13 part 1): a rig's skinned body performs a clip in a room and a
Kinect v1 model renders what the sensor would report, with ground truth.

Library (plain functions over numpy arrays; no sockets):

* :mod:`.camera` — :class:`KinectV1` (intrinsics at 320×240 / 640×480, tripod pose, ``noise``:
  disparity noise and 1/8 px quantisation);
* :mod:`.rasterize` — z-buffer of a mesh; :mod:`.ir_shadow` — the projector's shadow;
  :mod:`.dropouts` — edge, grazing-angle and hole masks;
* :mod:`.render` — :func:`render_frame` ``(vertices, faces, face_labels, camera, rng) ->
  (depth uint16 mm, labels uint8)``, :func:`render_ideal`, :class:`Room`, :class:`Artifacts`;
* :mod:`.body_parts` — the label legend (:data:`LEGEND`) and rig joint → part;
* :mod:`.body` — :class:`Body` (rig + mesh + LBS, NiTE-15 landmarks);
* :mod:`.motion` — BVH / bag → the body's poses at the camera rate;
* :mod:`.simulate` — :class:`Simulator`, :func:`simulate_clip` (frames with truth).

The ``depth_sim`` node (:mod:`.node`) publishes the frames live; ``depthpuppet bag render``
(:mod:`.cli`) writes them to a bag.
"""

from .body import Body
from .body_parts import LEGEND
from .camera import KinectV1, RESOLUTIONS
from .render import Artifacts, Room, render_frame, render_ideal
from .simulate import SimFrame, Simulator, simulate_clip

__all__ = ["Artifacts", "Body", "KinectV1", "LEGEND", "RESOLUTIONS", "Room", "SimFrame", "Simulator",
           "render_frame", "render_ideal", "simulate_clip"]
