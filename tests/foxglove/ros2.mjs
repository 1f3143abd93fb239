// ROS 2 decoding the way Foxglove does it: a ros2msg schema text parsed by @foxglove/rosmsg,
// CDR payloads read by @foxglove/rosmsg2-serialization's MessageReader.
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

// A reader for one channel; throws with the parser's message when the schema text is bad.
export function cdrReader(schemaEncoding, schemaText) {
  if (schemaEncoding !== "ros2msg") {
    throw new Error(`schema encoding ${schemaEncoding}, expected ros2msg`);
  }
  return new MessageReader(parse(schemaText, { ros2: true }));
}

// A decoded message as plain JSON: bigints as numbers when safe (strings otherwise), typed
// arrays (uint8[] data, float64[] velocity) as lists.
export function plain(value) {
  if (typeof value === "bigint") {
    return Number.isSafeInteger(Number(value)) ? Number(value) : value.toString();
  }
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}
