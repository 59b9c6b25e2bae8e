# live.yaml tracker:=true — the depth tracker makes /skeleton (run the sensor with skeleton:=off
# if NiTE2 is installed, or both publish /skeleton).
nodes:
  - name: tracker
    node: tracker
    params: {mode: always}
