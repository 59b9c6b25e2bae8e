# live.yaml tracker:=false — no depth tracker: /skeleton only from NiTE2 (if installed).
nodes: []
