// Decodes every message of an MCAP file with Foxglove's npm libraries and prints one JSON
// object: {ok, profile, channels: {topic: {type, encoding, count, first_ns, last_ns, errors}},
// metadata: [names], problems: [...], messages: {topic: [{log_time_ns, msg}]}}.
//   node mcap-check.mjs FILE.mcap [--dump TOPIC]...
// --dump adds the decoded messages of TOPIC (all of them) under "messages".
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { open } from "node:fs/promises";
import { cdrReader, plain } from "./ros2.mjs";

const args = process.argv.slice(2);
const file = args.shift();
const dump = new Set();
while (args.length) {
  const flag = args.shift();
  if (flag !== "--dump" || !args.length) {
    console.error(`usage: node mcap-check.mjs FILE.mcap [--dump TOPIC]... (bad argument ${flag})`);
    process.exit(2); // nothing written to stdout yet
  }
  dump.add(args.shift());
}

const out = { ok: true, profile: null, channels: {}, metadata: [], problems: [], messages: {} };
const fh = await open(file, "r");
try {
  const reader = await McapIndexedReader.Initialize({
    readable: new FileHandleReadable(fh),
    decompressHandlers: await loadDecompressHandlers(),
  });
  out.profile = reader.header.profile;
  const decoders = new Map();
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    out.channels[ch.topic] = {
      type: schema?.name ?? null,
      encoding: `${ch.messageEncoding}/${schema?.encoding}`,
      count: 0,
      first_ns: null,
      last_ns: null,
      errors: 0,
    };
    if (ch.messageEncoding !== "cdr") {
      out.problems.push(`${ch.topic}: message encoding ${ch.messageEncoding}, expected cdr`);
      continue;
    }
    try {
      decoders.set(ch.id, cdrReader(schema?.encoding, new TextDecoder().decode(schema.data)));
    } catch (e) {
      out.problems.push(`${ch.topic}: schema ${schema?.name}: ${e.message}`);
    }
    if (dump.has(ch.topic)) out.messages[ch.topic] = [];
  }
  for await (const m of reader.readMessages()) {
    const ch = reader.channelsById.get(m.channelId);
    const info = out.channels[ch.topic];
    const t = Number(m.logTime);
    info.count += 1;
    info.first_ns = info.first_ns === null ? t : Math.min(info.first_ns, t);
    info.last_ns = info.last_ns === null ? t : Math.max(info.last_ns, t);
    const decoder = decoders.get(m.channelId);
    let msg;
    try {
      if (!decoder) throw new Error("no decoder");
      msg = decoder.readMessage(m.data);
    } catch (e) {
      info.errors += 1;
      continue;
    }
    if (dump.has(ch.topic)) out.messages[ch.topic].push({ log_time_ns: t, msg: plain(msg) });
  }
  for await (const md of reader.readMetadata()) out.metadata.push(md.name);
} catch (e) {
  out.problems.push(`${file}: ${e.message}`);
} finally {
  await fh.close();
}
for (const [topic, info] of Object.entries(out.channels)) {
  if (info.errors) out.problems.push(`${topic}: ${info.errors} messages do not decode`);
}
out.ok = out.problems.length === 0;
process.exitCode = out.ok ? 0 : 1; // no process.exit(): it would cut a long stdout short
console.log(JSON.stringify(out));
