// The live page: a Foxglove WebSocket client (subprotocol foxglove.sdk.v1) that decodes the
// CDR messages itself from the ros2msg schemas the server advertises. No library, no build.
"use strict";

const TANKS = ["T1", "T2", "TLA", "TRA", "T3", "T4"];
const VALVES = ["V1", "V2", "VLA", "VRA", "V3", "V4"];
const FULL_LEVEL = 100;
const TOPICS = ["/fuel/levels", "/fuel/true_levels", "/fuel/valves", "/fuel/valve_cmd",
                "/fuel/imbalance", "/trial/events", "/fuel/diagnosis", "/live/best_achievable"];
const SUBPROTOCOL = "foxglove.sdk.v1";

// --- ros2msg schemas and CDR -------------------------------------------------------------
const SIZES = { bool: 1, byte: 1, char: 1, int8: 1, uint8: 1, int16: 2, uint16: 2,
                int32: 4, uint32: 4, float32: 4, int64: 8, uint64: 8, float64: 8 };

/** The types of a ros2msg definition (the top-level .msg text, then each dependency after a
 * line of 80 '=' and 'MSG: pkg/Type'), by 'pkg/Type': lists of {name, type, array, length}. */
function parseDefinition(schemaName, text) {
  const parts = schemaName.split("/");
  let current = `${parts[0]}/${parts[parts.length - 1]}`;
  const sources = {};
  let lines = [];
  for (const line of text.split("\n")) {
    if (/^={80}\s*$/.test(line)) { sources[current] = lines; lines = []; current = null; continue; }
    const named = line.match(/^MSG: (\S+)/);
    if (named && current === null) { current = named[1].replace("/msg/", "/"); continue; }
    lines.push(line);
  }
  sources[current] = lines;
  const types = {};
  for (const [key, body] of Object.entries(sources)) {
    const pkg = key.split("/")[0];
    types[key] = [];
    for (const raw of body) {
      const line = raw.replace(/#.*/, "").trim();
      if (!line || /^\S+\s+\w+\s*=/.test(line)) continue;  // empty, or a constant
      const [typeText, name] = line.split(/\s+/);
      const m = typeText.match(/^([^\[<]+)(?:<=\d+)?(\[(?:<=)?(\d*)\])?$/);
      let base = m[1];
      if (!(base in SIZES) && base !== "string" && base !== "wstring") {
        base = base.includes("/") ? base.replace("/msg/", "/")
          : base === "Header" ? "std_msgs/Header" : `${pkg}/${base}`;
      }
      types[key].push({ name, type: base, array: Boolean(m[2]),
                        length: m[3] ? Number(m[3]) : null });
    }
  }
  return { root: `${parts[0]}/${parts[parts.length - 1]}`, types };
}

class CdrReader {
  constructor(bytes) {
    this.bytes = bytes;
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    this.le = bytes[1] === 1;  // the encapsulation header: 0x0001 is little-endian CDR
    this.offset = 4;
  }
  align(size) { this.offset += (size - ((this.offset - 4) % size)) % size; }
  primitive(type) {
    const size = SIZES[type];
    this.align(size);
    const v = this.view, o = this.offset;
    this.offset += size;
    switch (type) {
      case "bool": return v.getUint8(o) !== 0;
      case "byte": case "char": case "uint8": return v.getUint8(o);
      case "int8": return v.getInt8(o);
      case "int16": return v.getInt16(o, this.le);
      case "uint16": return v.getUint16(o, this.le);
      case "int32": return v.getInt32(o, this.le);
      case "uint32": return v.getUint32(o, this.le);
      case "float32": return v.getFloat32(o, this.le);
      case "float64": return v.getFloat64(o, this.le);
      case "int64": return Number(v.getBigInt64(o, this.le));
      case "uint64": return Number(v.getBigUint64(o, this.le));
    }
    throw new Error(`unknown type ${type}`);
  }
  string() {
    const length = this.primitive("uint32");  // with its terminating NUL
    const text = new TextDecoder().decode(this.bytes.subarray(this.offset,
                                                              this.offset + Math.max(0, length - 1)));
    this.offset += length;
    return text;
  }
}

function decodeValue(reader, types, type) {
  if (type === "string" || type === "wstring") return reader.string();
  if (type in SIZES) return reader.primitive(type);
  const fields = types[type];
  if (!fields) throw new Error(`no definition of ${type}`);
  const message = {};
  for (const field of fields) {
    if (field.array) {
      const count = field.length ?? reader.primitive("uint32");
      const items = new Array(count);
      for (let i = 0; i < count; i++) items[i] = decodeValue(reader, types, field.type);
      message[field.name] = items;
    } else {
      message[field.name] = decodeValue(reader, types, field.type);
    }
  }
  return message;
}

function makeDecoder(channel) {
  if (channel.encoding === "json") {
    return (bytes) => JSON.parse(new TextDecoder().decode(bytes));
  }
  if (channel.encoding !== "cdr" || channel.schemaEncoding !== "ros2msg") return null;
  const { root, types } = parseDefinition(channel.schemaName, channel.schema);
  return (bytes) => decodeValue(new CdrReader(bytes), types, root);
}

// --- what the page knows -----------------------------------------------------------------
const stampNs = (stamp) => stamp.sec * 1e9 + stamp.nanosec;
const frameOf = (run, trial) => `trial ${trial}` + (run ? ` of ${run}` : "");
/** The trial a plant state message belongs to, as ``frameOf`` names it: its frame without
 * the start stamp (a trial run again keeps its number; its started event resets it). */
const trialOf = (m) => m.header.frame_id.replace(/ #\d+$/, "");
const statusOf = (message, name) => {
  const found = message.status.find((s) => s.name === name);
  if (!found) return null;
  const values = { "": found.message };
  for (const kv of found.values) values[kv.key] = kv.value;
  return values;
};

let state = freshState();

function freshState() {
  return {
    session: null, current: null, currentNs: -1, trials: {}, limits: {}, series: {},
    levels: {}, measured: {}, applied: null, commanded: null, controller: null,
    diagnosis: null, simNs: null,
  };
}

/** A message of the trial whose frame is ``frame``, stamped ``ns``: a newer trial's first
 * message makes it the one shown (topics arrive in no fixed order, so a late message of
 * the previous trial changes nothing). Returns whether it belongs to the trial shown. */
function noteFrame(frame, ns) {
  if (frame !== state.current) {
    if (ns < state.currentNs) return false;
    state.current = frame;
    state.levels = {}; state.measured = {}; state.applied = null; state.commanded = null;
  }
  state.currentNs = Math.max(state.currentNs, ns);
  return true;
}

const handlers = {
  "/fuel/true_levels": (m) => {
    if (noteFrame(trialOf(m), stampNs(m.header.stamp))) {
      state.levels = { ns: stampNs(m.header.stamp), names: m.name, values: m.position };
    }
  },
  "/fuel/levels": (m) => {
    if (noteFrame(trialOf(m), stampNs(m.header.stamp))) {
      state.measured = { ns: stampNs(m.header.stamp), names: m.name, values: m.position };
    }
  },
  "/fuel/valves": (m) => {
    if (noteFrame(trialOf(m), stampNs(m.header.stamp))) state.applied = m.position;
  },
  "/fuel/valve_cmd": (m) => {
    const ns = stampNs(m.header.stamp);
    if (ns >= state.currentNs - 1) {  // commands carry no trial frame: the newest one
      state.commanded = m.position;
      state.controller = m.header.frame_id || state.controller;
    }
  },
  "/fuel/imbalance": (m) => {
    const ns = stampNs(m.header.stamp);
    const frame = trialOf(m);
    if (!noteFrame(frame, ns) && !(frame in state.series)) return;
    const series = (state.series[frame] ??= new Map());
    series.set(ns, m.position[0]);
  },
  "/trial/events": (m) => {
    const values = statusOf(m, "trial");
    if (!values) return;
    const frame = frameOf(values.run, values.trial);
    const trial = (state.trials[frame] ??= {});
    if (values[""] === "started") {  // the newest trial: the plant sends its events in order
      const ns = stampNs(m.header.stamp);
      if (trial.startNs !== undefined && trial.startNs !== ns) {  // a restarted plant's
        delete state.series[frame];
        delete state.limits[frame];
        delete trial.ended;
      }
      Object.assign(trial, { started: values, startNs: ns });
      if (frame !== state.current) state.currentNs = -1;
      noteFrame(frame, ns);
      state.currentNs = ns;
    } else if (values[""] === "ended") {
      trial.ended = values;
    }
  },
  "/fuel/diagnosis": (m) => { state.diagnosis = statusOf(m, "diagnosis"); },
  "/live/best_achievable": (m) => { state.limits[frameOf(m.run, m.trial)] = m; },
};

// --- drawing -----------------------------------------------------------------------------
const $ = (id) => document.getElementById(id);
const fixed = (x, digits = 2) => (typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "-");

function buildPage() {
  const gauges = $("gauges");
  TANKS.forEach((tank, i) => {
    if (i === 3) gauges.appendChild(Object.assign(document.createElement("div"), { className: "gap" }));
    const gauge = document.createElement("div");
    gauge.className = "gauge";
    gauge.id = `gauge-${tank}`;
    gauge.innerHTML = `<div class="tank"><div class="fill" id="fill-${tank}"></div>` +
      `<div class="marker" id="marker-${tank}"></div></div>` +
      `<div class="tank-name">${tank}</div>` +
      `<div class="readout">true <span class="true-level" id="level-true-${tank}">-</span></div>` +
      `<div class="readout">measured <span class="measured-level" id="level-measured-${tank}">-</span></div>`;
    gauges.appendChild(gauge);
  });
  const head = document.querySelector("#valves thead tr");
  for (const valve of VALVES) {
    head.appendChild(Object.assign(document.createElement("th"), { textContent: valve }));
    for (const row of ["commanded", "applied"]) {
      const cell = Object.assign(document.createElement("td"), { id: `valve-${row}-${valve}`,
                                                                 textContent: "-" });
      $(`valves-${row}`).appendChild(cell);
    }
  }
}

function showLevels(kind, levels) {
  for (const [i, tank] of TANKS.entries()) {
    const j = levels.names ? levels.names.indexOf(tank) : -1;
    const value = j >= 0 ? levels.values[j] : undefined;
    const text = $(`level-${kind}-${tank}`);
    text.textContent = fixed(value);
    text.dataset.stampNs = levels.ns ?? "";
    const height = `${Math.max(0, Math.min(100, (value ?? 0) / FULL_LEVEL * 100))}%`;
    if (kind === "true") $(`fill-${tank}`).style.height = height;
    else $(`marker-${tank}`).style.bottom = height;
  }
}

function showValves(row, positions) {
  VALVES.forEach((valve, i) => {
    const cell = $(`valve-${row}-${valve}`);
    const value = positions ? positions[i] : undefined;
    cell.textContent = value === undefined ? "-" : value ? "open" : "closed";
    cell.className = value === undefined ? "" : value ? "open" : "closed";
  });
}

function drawImbalance(trial, series, limit) {
  const canvas = $("imbalance-chart");
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, left = 48, bottom = 28, top = 10, right = 12;
  g.clearRect(0, 0, w, h);
  const dt = Number(trial?.started?.dt ?? limit?.dt ?? 1);
  const start = trial?.startNs ?? (series.length ? series[0][0] : 0);
  const points = series.map(([ns, d]) => [(ns - start) / (dt * 1e9), d]);
  const best = limit && limit.available ? limit.imbalance.map((d, k) => [k, d]) : [];
  const all = points.concat(best);
  const xMax = Math.max(10, ...all.map((p) => p[0]));
  const yMax = Math.max(1, ...all.map((p) => p[1])) * 1.1;
  const x = (s) => left + (s / xMax) * (w - left - right);
  const y = (d) => h - bottom - (d / yMax) * (h - bottom - top);
  g.strokeStyle = "#9aa3ad"; g.fillStyle = "#5b6470"; g.font = "12px sans-serif";
  g.beginPath(); g.moveTo(left, top); g.lineTo(left, h - bottom); g.lineTo(w - right, h - bottom);
  g.stroke();
  for (let k = 0; k <= 4; k++) {
    const d = (yMax / 1.1) * k / 4;
    g.fillText(d.toFixed(0), 4, y(d) + 4);
  }
  g.fillText("step", (left + w - right) / 2 - 12, h - 8);
  g.fillText("0", left - 3, h - 10);
  g.fillText(xMax.toFixed(0), x(xMax) - 12, h - 10);
  const line = (pts, color, dash) => {
    if (!pts.length) return;
    g.strokeStyle = color; g.lineWidth = 2; g.setLineDash(dash);
    g.beginPath();
    pts.forEach(([s, d], i) => (i ? g.lineTo(x(s), y(d)) : g.moveTo(x(s), y(d))));
    g.stroke(); g.setLineDash([]);
  };
  line(best, "#2e7d32", [6, 4]);
  line(points, "#c62828", []);
  const now = points.length ? points[points.length - 1][1] : undefined;
  const worst = points.length ? Math.max(...points.map((p) => p[1])) : undefined;
  let text = `now ${fixed(now)}, max so far ${fixed(worst)}`;
  if (limit) {
    text += limit.available
      ? `; best achievable for ${trial?.started?.scenario ?? limit.fault}: max ${fixed(limit.max_imbalance)}, ` +
        `total ${fixed(limit.total_imbalance, 1)}`
      : `; best achievable: ${limit.reason}`;
  }
  $("imbalance-legend").textContent = text;
}

function render() {
  renderPending = false;
  const frame = state.current;
  const trial = frame ? state.trials[frame] : undefined;
  const started = trial?.started;
  $("trial-run").textContent = started ? started.run || "(unnamed)" : "-";
  $("trial-number").textContent = started ? started.trial : frame ?? "-";
  $("trial-state").textContent = trial?.ended
    ? `${trial.ended.outcome}: ${trial.ended.steps} steps, max imbalance ` +
      `${fixed(Number(trial.ended.max_imbalance))}, total ${fixed(Number(trial.ended.total_imbalance), 1)}`
    : started ? "running" : "-";
  $("trial-fault").textContent = started
    ? (started.scenario ?? (started.tank && started.tank !== started.fault ? `${started.fault} (${started.tank})` : started.fault))
    : "-";
  for (const gauge of document.querySelectorAll(".gauge")) {
    gauge.classList.toggle("leaking", Boolean(started) && gauge.id === `gauge-${started.tank}`);
  }
  const diagnosis = state.diagnosis;
  $("trial-diagnosis").textContent = diagnosis
    ? `${diagnosis[""] || "none"}` + (diagnosis.decided_step !== undefined
      ? ` (decided on step ${diagnosis.decided_step})` : " (told by the fault injector)") : "-";
  $("trial-controller").textContent = state.controller ?? "-";
  $("trial-noise").textContent = started ? `${started.noise_sigma} (${started.noise_mode})` : "-";
  $("trial-mode").textContent = started ? `${started.mode}, dt ${started.dt} s` : "-";
  $("sim-time").textContent = state.simNs === null ? "-" : (state.simNs / 1e9).toFixed(2);
  showLevels("true", state.levels);
  showLevels("measured", state.measured);
  showValves("commanded", state.commanded);
  showValves("applied", state.applied);
  const series = [...(state.series[frame] ?? new Map()).entries()].sort((a, b) => a[0] - b[0]);
  drawImbalance(trial, series, frame ? state.limits[frame] : undefined);
  for (const key of Object.keys(state.series)) {  // keep the trial shown and the one before
    if (key !== frame && Object.keys(state.series).length > 2) delete state.series[key];
  }
}

let renderPending = false;
function scheduleRender() {
  if (!renderPending) { renderPending = true; setTimeout(render, 50); }
}

// --- the connection ----------------------------------------------------------------------
let socket = null;

async function wsUrl() {
  const given = new URLSearchParams(location.search).get("ws");
  if (given) return given;
  const config = await (await fetch("config.json", { cache: "no-store" })).json();
  return `ws://${location.hostname}:${config.ws_port}`;
}

async function connect() {
  let url;
  try {
    url = await wsUrl();
  } catch (err) {
    setConnection(false, "no server");
    setTimeout(connect, 1000);
    return;
  }
  $("ws-url").textContent = url;
  const channels = new Map();       // channel id -> {topic, decode}
  const bySubscription = new Map();  // subscription id -> channel
  let nextSubscription = 1;
  socket = new WebSocket(url, [SUBPROTOCOL]);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => setConnection(true, "connected");
  socket.onclose = () => {
    setConnection(false, "disconnected: reconnecting");
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    if (typeof event.data === "string") {
      const message = JSON.parse(event.data);
      if (message.op === "serverInfo") {
        if (state.session !== null && state.session !== message.sessionId) state = freshState();
        state.session = message.sessionId;
      } else if (message.op === "advertise") {
        const subscriptions = [];
        for (const channel of message.channels) {
          if (!TOPICS.includes(channel.topic)) continue;
          const decode = makeDecoder(channel);
          if (!decode) continue;
          const entry = { topic: channel.topic, decode };
          channels.set(channel.id, entry);
          const id = nextSubscription++;
          bySubscription.set(id, entry);
          subscriptions.push({ id, channelId: channel.id });
        }
        if (subscriptions.length) socket.send(JSON.stringify({ op: "subscribe", subscriptions }));
      } else if (message.op === "unadvertise") {
        for (const id of message.channelIds) channels.delete(id);
      }
      return;
    }
    const bytes = new Uint8Array(event.data);
    const view = new DataView(event.data);
    if (bytes[0] === 1) {  // message data: subscription id, log time, payload
      const entry = bySubscription.get(view.getUint32(1, true));
      if (!entry) return;
      try {
        handlers[entry.topic](entry.decode(bytes.subarray(13)));
      } catch (err) {
        console.error(entry.topic, err);
        return;
      }
      scheduleRender();
    } else if (bytes[0] === 2) {  // time
      state.simNs = Number(view.getBigUint64(1, true));
      scheduleRender();
    }
  };
}

function setConnection(connected, text) {
  document.body.dataset.connected = String(connected);
  $("connection").textContent = text;
}

buildPage();
connect();
