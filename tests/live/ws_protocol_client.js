// A Foxglove WebSocket client the rig did not write: the npm package @foxglove/ws-protocol's
// FoxgloveClient over the npm `ws` WebSocket, which offers only the subprotocol
// "foxglove.websocket.v1" (as Lichtblick, PlotJuggler and older Foxglove clients do).
// It connects to the live view at argv[2], subscribes to /plant/sample, counts N messages
// (argv[3]) and prints one JSON line: what it negotiated, saw and received.
//
//   node ws_protocol_client.js HOST:PORT N      (NODE_PATH: where the packages are)
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [addr, want] = [process.argv[2], Number(process.argv[3] || 100)];
const ws = new WebSocket(`ws://${addr}`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const seen = { subprotocol: null, server: null, topics: [], messages: 0, times: 0, stamps: [] };
let sub = null;
const done = (code) => {
  console.log(JSON.stringify(seen));
  client.close();
  process.exit(code);
};
setTimeout(() => done(1), 20000);
client.on("open", () => { seen.subprotocol = ws.protocol; });
client.on("serverInfo", (info) => { seen.server = info.name; });
client.on("advertise", (channels) => {
  for (const c of channels) {
    seen.topics.push(c.topic);
    if (c.topic === "/plant/sample" && sub === null) sub = client.subscribe(c.id);
  }
});
client.on("time", () => { seen.times += 1; });
client.on("message", (m) => {
  if (m.subscriptionId !== sub) return;
  seen.messages += 1;
  if (seen.stamps.length < 2) seen.stamps.push(m.timestamp.toString());
  if (seen.messages >= want) done(0);
});
client.on("error", (e) => { seen.error = String(e && e.message ? e.message : e); });
client.on("close", () => done(seen.messages >= want ? 0 : 1));
