# An include that lets Foxglove (or Lichtblick) watch the graph live: a Foxglove WebSocket server
# publishing the skeleton, rig, character, depth image and diagnostics with Foxglove's schemas.
#   include: [launch/foxglove.yaml]                                   # in another launch file
#   include: [{file: launch/foxglove.yaml, args: {foxglove_port: 0}}]
# Then in Foxglove: Open connection > Foxglove WebSocket > ws://127.0.0.1:8765, and
# Layout > Import from file > launch/foxglove_layout.json. Loopback only unless foxglove_host says
# otherwise (0.0.0.0 lets anyone who reaches the machine watch: on purpose only).
args:
  foxglove_host: {default: 127.0.0.1, description: "address the Foxglove server listens on"}
  foxglove_port: {default: 8765, description: "its TCP port (0: any free port, logged)"}
  foxglove_max_rate: {default: 0.0, description: "at most this many /mesh and /depth frames a second (0: all)"}
nodes:
  - name: foxglove
    node: foxglove
    respawn: true
    params: {host: $(arg foxglove_host), port: $(arg foxglove_port), max_rate: $(arg foxglove_max_rate)}
