# The graph fed from a bag instead of the sensor: replay -> clean (filter) -> retarget -> skin.
#   depthpuppet launch launch/replay.yaml bag:=take.mcap
#   depthpuppet launch launch/replay.yaml bag:=take.mcap rate:=0.5 loop:=true
#   depthpuppet launch launch/replay.yaml bag:=take.mcap fast:=true        # offline, as fast as skin keeps up
# In fast mode the replay paces itself on /mesh (the last stage's output carries the source stamp), so
# no stage drops a frame; see nodes/bag/replay_node.py. Playing starts once the nodes in `wait` run.
# To record the result from the first frame, include launch/logging.yaml and wait for it too:
#   include: [{file: launch/replay.yaml, args: {bag: take.mcap, wait: "[clean, retarget, skin, recorder]"}},
#             {file: launch/logging.yaml, args: {take: out/processed.mcap}}]
args:
  bag: {description: "bag to play (depthpuppet bag record / bag import)"}
  rig: {default: rigs/makehuman/rig.yaml, description: "character rig"}
  lag: {default: 4, description: "filter delay in frames (4 = 133 ms at 30 Hz)"}
  rate: {default: 1.0, description: "playback speed factor (real-time mode)"}
  loop: {default: false, description: "play the bag again and again"}
  start: {default: 0.0, description: "skip the first START seconds of the bag"}
  fast: {default: false, description: "offline: as fast as the graph consumes, without loss"}
  wait: {default: "[clean, retarget, skin]", description: "nodes to wait for before playing (add recorder with logging.yaml)"}
nodes:
  - name: source
    node: replay
    required: true            # the launch ends with the bag
    params: {bag: $(arg bag), rate: $(arg rate), loop: $(arg loop), start: $(arg start), fast: $(arg fast),
             pace_on: /mesh, wait_nodes: $(arg wait), wait_timeout: 30.0}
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
