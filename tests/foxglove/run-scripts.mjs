// Runs the user scripts of a Foxglove layout on an MCAP file, the way Foxglove feeds them: each
// script (TypeScript, compiled with the typescript package) gets the decoded messages of its
// `inputs` in log-time order; what it returns is published on its `output` topic. Prints one
// JSON object: {ok, problems, scripts: {key: {name, inputs, output, count, messages: [...]}}}.
//   node run-scripts.mjs LAYOUT.json FILE.mcap
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { open, readFile } from "node:fs/promises";
import ts from "typescript";
import { cdrReader, plain } from "./ros2.mjs";

const [layoutFile, mcapFile] = process.argv.slice(2);
const layout = JSON.parse(await readFile(layoutFile, "utf8"));
const out = { ok: true, problems: [], scripts: {} };

// Strict TypeScript, ES2022 library only (a user script runs in a worker: no DOM).
const COMPILER = {
  module: ts.ModuleKind.ESNext,
  target: ts.ScriptTarget.ES2022,
  lib: ["lib.es2022.d.ts"],
  strict: true,
  noEmit: true,
  types: [],
};

// Type-check every script in one program, as Foxglove's editor does: every error is a problem.
function typeCheck(sources) {
  const files = new Map(Object.entries(sources).map(([key, src]) => [`/${key}.ts`, src]));
  const host = ts.createCompilerHost(COMPILER);
  const original = host.getSourceFile;
  host.getSourceFile = (name, lang, ...rest) =>
    files.has(name) ? ts.createSourceFile(name, files.get(name), lang) : original.call(host, name, lang, ...rest);
  const program = ts.createProgram([...files.keys()], COMPILER, host);
  for (const d of ts.getPreEmitDiagnostics(program)) {
    const where = d.file ? d.file.fileName.slice(1, -3) + ": " : "";
    out.problems.push(where + ts.flattenDiagnosticMessageText(d.messageText, "\n"));
  }
}

async function load(node) {
  const js = ts.transpileModule(node.sourceCode, { compilerOptions: { ...COMPILER, noEmit: false } });
  const url = "data:text/javascript;base64," + Buffer.from(js.outputText).toString("base64");
  return import(url);
}

typeCheck(Object.fromEntries(Object.entries(layout.userNodes ?? {}).map(([k, n]) => [k, n.sourceCode])));
const scripts = [];
for (const [key, node] of Object.entries(layout.userNodes ?? {})) {
  try {
    const mod = await load(node);
    scripts.push({ key, mod });
    out.scripts[key] = { name: node.name, inputs: mod.inputs, output: mod.output, count: 0, messages: [] };
  } catch (e) {
    out.problems.push(`${key}: does not load: ${e.message}`);
  }
}

const fh = await open(mcapFile, "r");
try {
  const reader = await McapIndexedReader.Initialize({
    readable: new FileHandleReadable(fh),
    decompressHandlers: await loadDecompressHandlers(),
  });
  const decoders = new Map();
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    decoders.set(ch.id, { topic: ch.topic, reader: cdrReader(schema.encoding, new TextDecoder().decode(schema.data)) });
  }
  const topics = new Set(Object.values(out.scripts).flatMap((s) => s.inputs));
  for (const t of topics) {
    if (![...decoders.values()].some((d) => d.topic === t)) out.problems.push(`input ${t}: not in ${mcapFile}`);
  }
  for await (const m of reader.readMessages({ topics: [...topics] })) {
    const { topic, reader: r } = decoders.get(m.channelId);
    const message = r.readMessage(m.data);
    for (const { key, mod } of scripts) {
      const s = out.scripts[key];
      if (!s.inputs.includes(topic)) continue;
      const result = mod.default({ topic, receiveTime: m.logTime, message });
      if (result === undefined) continue;
      s.count += 1;
      s.messages.push({ log_time_ns: Number(m.logTime), msg: plain(result) });
    }
  }
} catch (e) {
  out.problems.push(`${mcapFile}: ${e.message}`);
} finally {
  await fh.close();
}
out.ok = out.problems.length === 0;
process.exitCode = out.ok ? 0 : 1;
console.log(JSON.stringify(out));
