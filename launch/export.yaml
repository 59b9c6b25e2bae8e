# An include that exports the performance while the graph runs (like logging.yaml records it):
#   include: [launch/export.yaml]                                        # in another launch file
#   include: [{file: launch/export.yaml, args: {bvh: out/take.bvh, gltf: out/take.glb}}]
# /pose becomes a BVH written frame by frame and an animated, skinned GLB of the rig's character
# (rewritten every 10 s and at the end). Ctrl-C on the launch finalises both; after a crash the
# BVH keeps every frame written. Default names: export-DATE-TIME.bvh / .glb in the working directory.
args:
  bvh: {default: auto, description: "BVH file to write (auto: export-DATE-TIME.bvh; empty: none)"}
  gltf: {default: auto, description: "GLB file to write (auto: export-DATE-TIME.glb; empty: none)"}
  rig: {default: rigs/makehuman/rig.yaml, description: "rig of the poses (an including file passes its own rig arg)"}
  units: {default: m, description: "BVH length unit: m or cm"}
  weights: {default: heat, description: "GLB skin weights: heat or artist (as the skin node's)"}
nodes:
  - name: exporter
    node: export
    respawn: false
    params: {rig: $(arg rig), bvh: $(arg bvh), gltf: $(arg gltf), units: $(arg units), weights: $(arg weights)}
