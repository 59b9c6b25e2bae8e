# Live: a depth camera through OpenNI2 drives the character.
#   depthpuppet launch launch/live.yaml                      # first connected device
#   depthpuppet launch launch/live.yaml uri:=dummy           # OpenNI2's Dummy device (no hardware)
#   depthpuppet launch launch/live.yaml uri:=take.oni        # an OpenNI2 recording
# /skeleton comes from NiTE2 when it is installed (NITE2_REDIST64 set, see the README).
args:
  rig: {default: rigs/makehuman/rig.yaml, description: "character rig"}
  uri: {default: "", description: "OpenNI2 device URI, 'dummy', or an .oni file ('' = any device)"}
nodes:
  - name: sensor
    node: sensor_openni2
    params: {uri: $(arg uri)}           # reconnects to an unplugged device by itself
  - name: retarget
    node: retarget
    params: {rig: $(arg rig)}
  - name: filter
    node: filter
  - name: skin
    node: skin
    params: {rig: $(arg rig)}
  - name: viewer
    node: viewer
    required: false
    respawn: true
