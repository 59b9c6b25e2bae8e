# The demo: a recorded take drives the MakeHuman character; no camera and no display needed.
# replay -> clean (filter on /skeleton) -> retarget -> skin -> viewer
#   depthpuppet launch launch/demo.yaml                       # frames + viewer.gif in out/demo/
#   depthpuppet launch launch/demo.yaml out:=/tmp/frames lag:=0 loop:=true
# The take (launch/demo_take.mcap) is CMU mocap clip 131_01 through the bag importer's sensor
# model: see launch/DEMO_DATA.md. With a display the viewer opens a window instead of writing frames.
args:
  bag: {default: launch/demo_take.mcap, description: "skeleton bag to play (bag import / bag record)"}
  rig: {default: rigs/makehuman/rig.yaml, description: "character rig"}
  rate: {default: 1.0, description: "playback speed factor"}
  loop: {default: false, description: "play the take again and again (stop with Ctrl-C)"}
  lag: {default: 4, description: "filter delay in frames (4 = 133 ms at 30 Hz; 0 = none)"}
  skinning: {default: dqs, description: "lbs or dqs"}
  headless: {default: auto, description: "auto | true | false (viewer window needs a display)"}
  out: {default: out/demo, description: "folder for the rendered frames"}
  frames: {default: auto, description: "write frames: auto (when headless) | true | false"}
  width: {default: 640, description: "frame width"}
  height: {default: 480, description: "frame height"}
  max_frames: {default: 0, description: "stop drawing after this many frames (0: all)"}
nodes:
  - name: source
    node: replay
    # restamp: stamps start "now", so the latency readout means what it would for a live sensor;
    # wait_for: the viewer subscribes to /skeleton/label once it can draw, so the take starts then
    params: {bag: $(arg bag), rate: $(arg rate), loop: $(arg loop), restamp: true,
             wait_for: [/skeleton/label], wait_timeout: 10.0}
  # as in live.yaml: wrong frames are rejected and smoothed in positions, before retarget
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
    params: {rig: $(arg rig), skinning: $(arg skinning)}
  - name: viewer
    node: viewer
    # the demo ends when the take has been drawn: the viewer exits 2 s after the last /mesh
    required: true
    params: {headless: $(arg headless), output_dir: $(arg out), width: $(arg width), height: $(arg height),
             write_frames: $(arg frames), max_frames: $(arg max_frames), idle_exit: 2.0}
