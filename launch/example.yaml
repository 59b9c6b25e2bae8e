# The runtime's own example graph: talker -> relay -> listener.
#   depthpuppet launch launch/example.yaml rate:=60
args:
  rate: {default: 30.0, description: "talker rate in Hz"}
nodes:
  - name: talker
    node: talker
    params: {rate: $(arg rate)}
  - name: relay
    node: relay
    params: {input: /skeleton, output: /skeleton/relayed}
    respawn: true
  - name: listener
    node: listener
    params: {topic: /skeleton/relayed, every: 30}
