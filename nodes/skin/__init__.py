"""Skinning: automatic bone weights (heat equilibrium), artist weights, LBS and DQS.

One algorithm per module: :mod:`.laplacian` (cotangent Laplacian), :mod:`.visibility`
(bone visibility by ray casting), :mod:`.mesh_cleanup` (welding, pieces), :mod:`.bone_heat`
(Baran & Popović 2007 weights), :mod:`.artist_weights` (MakeHuman .mhw, glTF skins),
:mod:`.weight_cache`, :mod:`.lbs`, :mod:`.dqs`; :mod:`.rig_weights` adapts a rig to them.
"""

__all__ = ["HEAT_CONSTANT", "bone_heat_weights", "top_influences", "LinearBlendSkinner",
           "DualQuaternionSkinner"]

_LAZY = {"HEAT_CONSTANT": "bone_heat", "bone_heat_weights": "bone_heat", "top_influences": "bone_heat",
         "LinearBlendSkinner": "lbs", "DualQuaternionSkinner": "dqs"}


def __getattr__(name):
    """Lazy exports (PEP 562): a cached rig's start-up never imports the weight solver."""
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(name)
