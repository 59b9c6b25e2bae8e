// A Foxglove WebSocket client for the tests: Foxglove's reference implementation of the protocol
// (npm @foxglove/ws-protocol, over the `ws` package), as the Foxglove app speaks it.
//
//   node ws_client.js URL OUT_DIR TOPIC[,TOPIC...] [--keep N] [--stall-after N]
//
// Subscribes to the listed topics as soon as they are advertised, writes the first N messages of
// each topic (every message of JSON channels) to OUT_DIR/<topic with / as _>.<k>.bin (raw message payloads, as received) and prints
// one JSON line per event: {"event": "advertise"|"message"|"stalled"|"resumed"|"close", ...}.
// --stall-after N: after N messages, stop reading the socket (the TCP connection stays open, the
// server's send buffer fills: a client that stopped reading); SIGUSR1 resumes reading.
"use strict";
const fs = require("fs");
const path = require("path");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, outDir, topicList, ...rest] = process.argv.slice(2);
const opt = (name, dflt) => { const i = rest.indexOf(name); return i >= 0 ? Number(rest[i + 1]) : dflt; };
const keep = opt("--keep", 5);
const stallAfter = opt("--stall-after", 0);
const wanted = new Set(topicList.split(","));
fs.mkdirSync(outDir, { recursive: true });

const print = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
// The SDK's server (foxglove-sdk >= 0.9) names the protocol "foxglove.sdk.v1": the same protocol as
// "foxglove.websocket.v1", renamed; ws-protocol >= 0.7.5 leaves the choice to the WebSocket.
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL],
                         { maxPayload: 256 * 1024 * 1024 });
const client = new FoxgloveClient({ ws });
const bySubscription = new Map();
const counts = new Map();
let total = 0;
let stalled = false;

client.on("serverInfo", (info) => print({ event: "serverInfo", name: info.name, capabilities: info.capabilities }));
client.on("advertise", (channels) => {
  for (const ch of channels) {
    print({ event: "advertise", topic: ch.topic, schemaName: ch.schemaName, encoding: ch.encoding,
            schemaEncoding: ch.schemaEncoding });
    if (wanted.has(ch.topic)) {
      const id = client.subscribe(ch.id);
      bySubscription.set(id, ch);
      fs.writeFileSync(path.join(outDir, ch.topic.replace(/\//g, "_") + ".schema"),
                       JSON.stringify({ schemaName: ch.schemaName, encoding: ch.encoding,
                                        schemaEncoding: ch.schemaEncoding, schema: ch.schema }));
    }
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = bySubscription.get(subscriptionId);
  if (!ch) return;
  const k = (counts.get(ch.topic) || 0) + 1;
  counts.set(ch.topic, k);
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  // JSON (diagnostics) is small: keep all of it
  if (k <= keep || ch.encoding === "json") fs.writeFileSync(path.join(outDir, `${ch.topic.replace(/\//g, "_")}.${k}.bin`), bytes);
  print({ event: "message", topic: ch.topic, schemaName: ch.schemaName, bytes: bytes.length, k,
          logTime: timestamp.toString(), receivedAt: Date.now() / 1000 });
  total += 1;
  if (stallAfter && total === stallAfter && !stalled) {
    stalled = true;
    ws._socket.pause();   // stop reading; the kernel's receive buffer fills, then the server's queue
    print({ event: "stalled", at: Date.now() / 1000 });
  }
});
client.on("error", (e) => print({ event: "error", message: String(e && e.message || e) }));
client.on("close", () => { print({ event: "close" }); process.exit(0); });
process.on("SIGUSR1", () => {
  if (stalled) { stalled = false; ws._socket.resume(); print({ event: "resumed", at: Date.now() / 1000 }); }
});
process.on("SIGTERM", () => process.exit(0));
setInterval(() => {}, 1000);   // a paused socket does not keep node's event loop alive
