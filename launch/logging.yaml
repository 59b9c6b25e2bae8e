# An include that records the graph to a bag:
#   include: [launch/logging.yaml]                              # in another launch file
#   include: [{file: launch/logging.yaml, args: {take: out/take.mcap}}]
# Every topic but /diagnostics is recorded; the file is finalised when the launch stops (Ctrl-C),
# and is readable up to its last chunk (1 s) even if the recorder is killed.
args:
  take: {default: "", description: "bag to write (default take-DATE-TIME.mcap in the working directory)"}
nodes:
  - name: recorder
    node: record
    respawn: false
    params: {output: $(arg take), exclude: [/diagnostics]}
