# live.yaml tracker:=auto — the depth tracker runs, and stands by while NiTE2 publishes /skeleton.
nodes:
  - name: tracker
    node: tracker
    respawn: true             # a crashed stage comes back (the launch reports it)
    params: {mode: auto}
