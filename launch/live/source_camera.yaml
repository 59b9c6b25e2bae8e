# live.yaml source:=camera — a depth camera through OpenNI2 (NiTE2's /skeleton when installed).
args:
  uri: {default: "", description: "OpenNI2 device URI, 'dummy', or an .oni file ('' = any device)"}
nodes:
  - name: sensor
    node: sensor_openni2
    params: {uri: $(arg uri)}           # reconnects to an unplugged device by itself
