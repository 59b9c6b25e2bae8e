# Live: a depth camera through OpenNI2 drives the character.
#   depthpuppet launch launch/live.yaml                      # first connected device
#   depthpuppet launch launch/live.yaml uri:=dummy           # OpenNI2's Dummy device (no hardware)
#   depthpuppet launch launch/live.yaml uri:=take.oni        # an OpenNI2 recording
# /skeleton comes from NiTE2 when it is installed (NITE2_REDIST64 set, see the README).
args:
  rig: {default: rigs/makehuman/rig.yaml, description: "character rig"}
  lag: {default: 4, description: "filter delay in frames (4 = 133 ms at 30 Hz)"}
  uri: {default: "", description: "OpenNI2 device URI, 'dummy', or an .oni file ('' = any device)"}
nodes:
  - name: sensor
    node: sensor_openni2
    params: {uri: $(arg uri)}           # reconnects to an unplugged device by itself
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
