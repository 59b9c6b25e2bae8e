# The runtime's own example graph: talker -> relay -> listener.
#   depthpuppet launch launch/example.yaml rate:=60
args:
  rate: {default: 30.0, description: "talker rate in Hz"}
nodes:
  - name: talker
    node: "tests.runtime.example_nodes:Talker"
    params: {rate: $(arg rate)}
  - name: relay
    node: "tests.runtime.example_nodes:Relay"
    params: {input: /skeleton, output: /skeleton/relayed}
    respawn: true
  - name: listener
    node: "tests.runtime.example_nodes:Listener"
    params: {topic: /skeleton/relayed, every: 30}
