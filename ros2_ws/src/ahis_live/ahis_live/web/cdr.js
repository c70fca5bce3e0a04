// ROS 2 message decoding for the scope page: a ros2msg schema (the text a
// Foxglove server advertises with a channel) and CDR bytes in, a plain object out.
// Written for this project; no external code. Handles every field kind the
// rig's messages use: primitives, strings, nested types, fixed and variable arrays.
"use strict";

const PRIMITIVES = {
  bool: [1, (r) => r.u8() !== 0], byte: [1, (r) => r.u8()], char: [1, (r) => r.u8()],
  int8: [1, (r) => r.i8()], uint8: [1, (r) => r.u8()],
  int16: [2, (r) => r.i16()], uint16: [2, (r) => r.u16()],
  int32: [4, (r) => r.i32()], uint32: [4, (r) => r.u32()],
  int64: [8, (r) => r.i64()], uint64: [8, (r) => r.u64()],
  float32: [4, (r) => r.f32()], float64: [8, (r) => r.f64()],
};

class CdrReader {
  constructor(bytes) {
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    if (bytes.byteLength < 4) throw new Error("CDR message shorter than its 4-byte header");
    this.le = (this.view.getUint8(1) & 1) === 1;   // encapsulation kind: odd = little endian
    this.pos = 4;                                   // alignment counts from after the header
  }
  align(n) { const r = (this.pos - 4) % n; if (r) this.pos += n - r; }
  need(n) { if (this.pos + n > this.view.byteLength) throw new Error("CDR message ends inside a field"); }
  u8() { this.need(1); return this.view.getUint8(this.pos++); }
  i8() { this.need(1); return this.view.getInt8(this.pos++); }
  num(size, get) { this.align(size); this.need(size); const v = get.call(this.view, this.pos, this.le); this.pos += size; return v; }
  i16() { return this.num(2, DataView.prototype.getInt16); }
  u16() { return this.num(2, DataView.prototype.getUint16); }
  i32() { return this.num(4, DataView.prototype.getInt32); }
  u32() { return this.num(4, DataView.prototype.getUint32); }
  f32() { return this.num(4, DataView.prototype.getFloat32); }
  f64() { return this.num(8, DataView.prototype.getFloat64); }
  // 64-bit integers as Numbers: exact below 2^53 (tick counters, nanoseconds of a run)
  i64() { return Number(this.num(8, DataView.prototype.getBigInt64)); }
  u64() { return Number(this.num(8, DataView.prototype.getBigUint64)); }
  string() {
    const n = this.u32();
    this.need(n);
    const bytes = new Uint8Array(this.view.buffer, this.view.byteOffset + this.pos, Math.max(0, n - 1));
    this.pos += n;
    return new TextDecoder().decode(bytes);
  }
}

// "pkg/msg/Name" | "pkg/Name" | "Name" (in package pkg) -> "pkg/Name"
function canonical(type, pkg) {
  if (type === "Header") return "std_msgs/Header";
  const parts = type.split("/");
  if (parts.length === 3) return parts[0] + "/" + parts[2];
  if (parts.length === 2) return type;
  return pkg + "/" + type;
}

// Parse a ros2msg schema: { root: "pkg/Name", types: { "pkg/Name": [fields] } }.
function parseSchema(schemaName, text) {
  const types = {};
  const sections = text.split(/\n=+\n/);
  let current = canonical(schemaName, "");
  sections.forEach((section, i) => {
    const lines = section.split("\n");
    if (i > 0) {
      const head = lines.findIndex((l) => l.startsWith("MSG:"));
      if (head < 0) throw new Error("schema section without a MSG: line");
      current = canonical(lines[head].slice(4).trim(), "");
      lines.splice(0, head + 1);
    }
    const pkg = current.split("/")[0];
    const fields = [];
    for (const raw of lines) {
      const line = raw.replace(/#.*/, "").trim();
      if (!line) continue;
      const m = line.match(/^(\S+)\s+(\w+)\s*(=)?/);
      if (!m) throw new Error(`schema line not understood: ${raw}`);
      if (m[3]) continue;                                // a constant
      const t = m[1].match(/^([^\[<]+)(?:<=\d+)?(?:\[(<=)?(\d*)\])?$/);
      if (!t) throw new Error(`field type not understood: ${m[1]}`);
      const base = t[1];
      const isArray = m[1].includes("[");
      const fixed = isArray && !t[2] && t[3] !== "" ? parseInt(t[3], 10) : null;
      const kind = PRIMITIVES[base] || base === "string" || base === "wstring" ? base : canonical(base, pkg);
      fields.push({ name: m[2], kind, isArray, fixed });
    }
    types[current] = fields;
  });
  return { root: canonical(schemaName, ""), types };
}

function readValue(r, kind, types) {
  const p = PRIMITIVES[kind];
  if (p) return p[1](r);
  if (kind === "string" || kind === "wstring") return r.string();
  const fields = types[kind];
  if (!fields) throw new Error(`schema has no definition of ${kind}`);
  const out = {};
  for (const f of fields) {
    if (f.isArray) {
      const n = f.fixed !== null ? f.fixed : r.u32();
      const arr = new Array(n);
      for (let i = 0; i < n; i++) arr[i] = readValue(r, f.kind, types);
      out[f.name] = arr;
    } else {
      out[f.name] = readValue(r, f.kind, types);
    }
  }
  return out;
}

// A decoder function for one channel: bytes (Uint8Array) -> object.
function makeDecoder(schemaName, schemaText) {
  const schema = parseSchema(schemaName, schemaText);
  return (bytes) => readValue(new CdrReader(bytes), schema.root, schema.types);
}

window.AhisCdr = { makeDecoder, parseSchema };
