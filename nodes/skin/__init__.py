"""Skinning: automatic bone weights (heat equilibrium), artist weights, LBS and DQS.

One algorithm per module: :mod:`.laplacian` (cotangent Laplacian), :mod:`.visibility`
(bone visibility by ray casting), :mod:`.mesh_cleanup` (welding, pieces), :mod:`.bone_heat`
(Baran & Popović 2007 weights), :mod:`.artist_weights` (MakeHuman .mhw, glTF skins),
:mod:`.weight_cache`, :mod:`.lbs`, :mod:`.dqs`; :mod:`.rig_weights` adapts a rig to them.
"""

from .bone_heat import HEAT_CONSTANT, bone_heat_weights, top_influences
from .dqs import DualQuaternionSkinner
from .lbs import LinearBlendSkinner

__all__ = ["HEAT_CONSTANT", "bone_heat_weights", "top_influences", "LinearBlendSkinner",
           "DualQuaternionSkinner"]
