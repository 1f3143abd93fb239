// Connects to a Foxglove WebSocket server with Foxglove's own client (@foxglove/ws-protocol),
// subscribes to topics and decodes their CDR messages with Foxglove's ROS 2 reader.
//   node live-client.mjs --url ws://127.0.0.1:8765 --topic /plant/odom [--topic T]...
//        [--count N] [--timeout S] [--retry S]
// Prints one JSON line per channel advertised ({"advertised": topic, type, encoding,
// schema_encoding, schema}) and one per subscription sent ({"subscribed": topic}), one per
// decoded message ({"topic", "log_time_ns", "msg"}), and last a summary line
// ({"done": true, "counts": {...}, "errors": [...]}). Ends once every topic has N messages (0:
// runs until the server closes), when the server closes, or after S seconds; exit status 0 if
// every topic got N messages (or, with N = 0, at least one) and nothing failed to decode.
// --retry S: keep trying to connect for S seconds (a server that is still starting).
import foxglove from "@foxglove/ws-protocol";
import WebSocket from "ws";
import { cdrReader, plain } from "./ros2.mjs";

const { FoxgloveClient } = foxglove;
// The Foxglove SDK's server speaks this subprotocol (ws-protocol 0.8's constant is the older
// foxglove.websocket.v1, which the SDK refuses); the messages are the same.
const SUBPROTOCOLS = ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];

const opts = { url: null, topics: [], count: 50, timeout: 60, retry: 0 };
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; i += 2) {
  const [k, v] = [argv[i], argv[i + 1]];
  if (k === "--url") opts.url = v;
  else if (k === "--topic") opts.topics.push(v);
  else if (k === "--count") opts.count = Number(v);
  else if (k === "--timeout") opts.timeout = Number(v);
  else if (k === "--retry") opts.retry = Number(v);
  else {
    console.error(`live-client: unknown option ${k}`);
    process.exit(2);
  }
}
if (!opts.url || !opts.topics.length) {
  console.error("usage: node live-client.mjs --url ws://HOST:PORT --topic T [--topic T]...");
  process.exit(2);
}

const counts = Object.fromEntries(opts.topics.map((t) => [t, 0]));
const errors = [];
const subs = new Map(); // subscription id -> {topic, reader}
const emit = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
let finished = false;

let client = null;
let timer = null;

// Print the summary and let node exit by itself once the socket is closed (process.exit()
// could cut stdout short).
function finish() {
  if (finished) return;
  finished = true;
  clearTimeout(timer);
  client?.close();
  const complete = opts.topics.every((t) => counts[t] >= Math.max(opts.count, 1));
  emit({ done: true, counts, errors });
  process.exitCode = complete && errors.length === 0 ? 0 : 1;
}

function connect(deadline) {
  const ws = new WebSocket(opts.url, SUBPROTOCOLS);
  let opened = false;
  ws.on("open", () => {
    opened = true;
  });
  ws.on("error", (e) => {
    if (!opened && Date.now() < deadline) {
      setTimeout(() => connect(deadline), 100);
    } else if (!opened) {
      errors.push(`cannot connect to ${opts.url}: ${e.message}`);
      finish();
    }
  });
  client = new FoxgloveClient({ ws });
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      emit({
        advertised: ch.topic,
        type: ch.schemaName,
        encoding: ch.encoding,
        schema_encoding: ch.schemaEncoding,
        schema: ch.schema,
      });
      if (!(ch.topic in counts)) continue;
      let reader = null;
      try {
        if (ch.encoding !== "cdr") throw new Error(`encoding ${ch.encoding}, expected cdr`);
        reader = cdrReader(ch.schemaEncoding, ch.schema);
      } catch (e) {
        errors.push(`${ch.topic}: ${e.message}`);
        continue;
      }
      subs.set(client.subscribe(ch.id), { topic: ch.topic, reader });
      emit({ subscribed: ch.topic });
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const sub = subs.get(subscriptionId);
    if (!sub || finished) return;
    try {
      const msg = sub.reader.readMessage(data);
      counts[sub.topic] += 1;
      emit({ topic: sub.topic, log_time_ns: plain(timestamp), msg: plain(msg) });
    } catch (e) {
      errors.push(`${sub.topic}: message does not decode: ${e.message}`);
    }
    if (opts.count > 0 && opts.topics.every((t) => counts[t] >= opts.count)) finish();
  });
  client.on("close", () => {
    if (opened) finish();
  });
}

timer = setTimeout(() => {
  errors.push(`timeout after ${opts.timeout} s`);
  finish();
}, opts.timeout * 1000);
connect(Date.now() + opts.retry * 1000);
