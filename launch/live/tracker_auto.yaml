# live.yaml tracker:=auto — the depth tracker runs, and stands by while NiTE2 publishes /skeleton.
nodes:
  - name: tracker
    node: tracker
    params: {mode: auto}
