# live.yaml source:=sim — the depth simulator in place of a camera (no /skeleton: the tracker makes it).
args:
  clip: {default: ../shared/data/mocap/cmu_ccrig/006_14.bvh, description: "sim: BVH clip or bag the body performs"}
  body: {default: rigs/riggedfigure/rig.yaml, description: "sim: rig of the rendered body"}
  seed: {default: 0, description: "sim: sensor-noise seed"}
  loop: {default: true, description: "sim: play the clip again at its end (false: the simulator exits)"}
nodes:
  - name: sensor
    node: depth_sim
    params: {clip: $(arg clip), body: $(arg body), seed: $(arg seed), loop: $(arg loop)}
    # the true floor and skeleton stay available for comparison; /floor is the tracker's
    remap: {/floor: /floor/truth}
