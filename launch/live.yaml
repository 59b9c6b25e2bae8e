# Live: a depth camera through OpenNI2 drives the character.
#   depthpuppet launch launch/live.yaml                      # first connected device
#   depthpuppet launch launch/live.yaml uri:=dummy           # OpenNI2's Dummy device (no hardware)
#   depthpuppet launch launch/live.yaml uri:=take.oni        # an OpenNI2 recording
#   depthpuppet launch launch/live.yaml source:=sim          # no camera: the depth simulator (clip:=, body:=)
# /skeleton comes from NiTE2 when it is installed (NITE2_REDIST64 set, see the README), else from
# the depth-only tracker node (tracker:=auto; tracker:=true forces it, tracker:=false turns it off).
args:
  rig: {default: rigs/makehuman/rig.yaml, description: "character rig"}
  lag: {default: 4, description: "filter delay in frames (4 = 133 ms at 30 Hz)"}
  uri: {default: "", description: "OpenNI2 device URI, 'dummy', or an .oni file ('' = any device)"}
  source: {default: camera, description: "camera (OpenNI2) | sim (depth simulator, launch/live/source_sim.yaml)"}
  tracker: {default: auto, description: "auto (when NiTE2 publishes no /skeleton) | true | false"}
  clip: {default: ../shared/data/mocap/cmu_ccrig/006_14.bvh, description: "source:=sim: BVH clip or bag the body performs"}
  body: {default: rigs/riggedfigure/rig.yaml, description: "source:=sim: rig of the rendered body"}
  seed: {default: 0, description: "source:=sim: sensor-noise seed"}
  headless: {default: auto, description: "auto | true | false (viewer window needs a display)"}
  out: {default: out/live, description: "headless viewer: folder for the rendered frames"}
  frames: {default: false, description: "headless viewer: write frames (true | false | auto)"}
include:
  - live/source_$(arg source).yaml
  - live/tracker_$(arg tracker).yaml
nodes:
  # wrong frames are easiest to see in positions: reject and smooth them before retarget
  # (measured better than filtering /pose: tests/benchmarks/bench_filter.py)
  - name: clean
    node: filter
    params: {input: skeleton, lag: $(arg lag)}
  - name: retarget
    node: retarget
    params: {rig: $(arg rig)}
    # no /pose/raw check after it: on clean motion it flagged ~7 % of frames and cost fidelity
    # (tests/benchmarks/bench_chain.py); the cleaned /skeleton is what the retarget trusts
    remap: {/skeleton: /skeleton/filtered, /pose/raw: /pose}
  - name: skin
    node: skin
    params: {rig: $(arg rig)}
  - name: viewer
    node: viewer
    required: false
    respawn: true
    params: {headless: $(arg headless), output_dir: $(arg out), write_frames: $(arg frames)}
