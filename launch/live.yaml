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
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {uri: $(arg uri)}           # reconnects to an unplugged device by itself
  # wrong frames are easiest to see in positions: reject and smooth them before retarget
  # (measured better than filtering /pose: tests/benchmarks/bench_filter.py)
  - name: clean
    node: filter
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {input: skeleton, lag: $(arg lag)}
  - name: retarget
    node: retarget
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {rig: $(arg rig)}
    remap: {/skeleton: /skeleton/filtered}
  # /pose/raw -> /pose: a last check on rotations (invalid or outlying poses), no added delay
  - name: filter
    node: filter
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {lag: 0, smooth: false}
  - name: skin
    node: skin
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {rig: $(arg rig)}
  - name: viewer
    node: viewer
    required: false
    respawn: true
