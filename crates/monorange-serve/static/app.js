// The live dashboard: frame records, stats and the source's status from /v1/events
// (Server-Sent Events), the annotated video from /v1/video.mjpg; both reconnect by
// themselves. A server with a token signs the browser in with a cookie, which both
// streams carry: the token is never in a URL here.
"use strict";

const WINDOW_S = 30;
const MAX_TRACKS = 6;
const COLOURS = ["#4cf", "#fc4", "#f6c", "#6f6", "#f84", "#c8f"];

// Recent frames: { t: seconds, tracks: { id: { d, ttc } } }.
let history = [];
let charts = { distance: null, ttc: null, ids: "" };

// A speed in m/s as whole km/h (never "-0").
function kmh(mps) {
  if (mps === null || mps === undefined) return "–";
  return `${Math.round(mps * 3.6) || 0} km/h`;
}

function fmt(v, digits, unit) {
  return v === null || v === undefined ? "–" : `${v.toFixed(digits)} ${unit}`;
}

function showObjects(record) {
  const body = document.querySelector("#objects tbody");
  const rows = record.objects
    .filter((o) => o.distance_m !== null)
    .sort((a, b) => a.distance_m - b.distance_m)
    .map((o) => {
      const tr = document.createElement("tr");
      tr.className = "object" + (o.lane === 0 ? " in-path" : "") + (o.lead ? " lead" : "");
      const cells = [
        o.track_id === null ? "–" : `#${o.track_id}`,
        o.lead ? `${o.class} (lead)` : o.class,
        laneName(o.lane),
        fmt(o.distance_m, 1, "m"),
        kmh(o.closing_speed_mps),
        fmt(o.ttc_s, 1, "s"),
      ];
      cells.forEach((text, i) => {
        const td = document.createElement("td");
        td.textContent = text;
        if (i >= 3) td.className = "num";
        tr.appendChild(td);
      });
      return tr;
    });
  body.replaceChildren(...rows);
}

// An object's lane in words: ours, or how many to the left or right.
function laneName(lane) {
  if (lane === null || lane === undefined) return "–";
  if (lane === 0) return "ours";
  return lane < 0 ? `${-lane} left` : `${lane} right`;
}

// Our lane as the frame found it, or what stood in for it and why.
function showLane(record) {
  const el = document.getElementById("lane");
  if (record.lane_width_m !== null && record.lane_width_m !== undefined) {
    const off = record.ego_offset_m;
    const side = off >= 0 ? "right of" : "left of";
    el.textContent = `lane ${record.lane_width_m.toFixed(1)} m, ${Math.abs(off).toFixed(2)} m ${side} centre`;
    el.title = "";
  } else {
    el.textContent = record.path_from === "lanes" ? "one lane line" : "no lanes: corridor";
    el.title = record.lanes_note || "";
  }
}

// The camera's mount the frame was measured with: given, or still being read off
// the road, or read from the lanes and the traffic (with how well it is known).
function showCamera(record) {
  const el = document.getElementById("camera");
  const e = record.camera_estimate;
  if (!e) {
    el.textContent = "camera: calibrating";
    el.dataset.state = "calibrating";
    el.title = record.lanes_note || "nothing gives the camera's height yet";
    return;
  }
  const from = { given: "camera file", lanes: "from the lanes", traffic: "from the traffic", fused: "from lanes + traffic" };
  const sigma = e.height_sigma_m === null ? "" : ` ± ${e.height_sigma_m.toFixed(2)}`;
  el.textContent = `camera ${e.height_m.toFixed(2)}${sigma} m, ${from[e.source] || e.source}`;
  el.dataset.state = e.scale_ready ? "ready" : "calibrating";
  el.title = e.scale_ready
    ? `pitch ${e.pitch_deg.toFixed(1)} degrees` + (e.yaw_deg === null ? "" : `, yaw ${e.yaw_deg.toFixed(1)}`)
    : "calibrating: lane departure and our speed from the dashes wait for a surer height";
}

function showWarnings(record) {
  const box = document.getElementById("warnings");
  box.hidden = record.warnings.length === 0;
  box.textContent = record.warnings.map((w) => w.message).join(" · ");
}

function showDescription(record) {
  if (record.description) {
    document.getElementById("description").textContent = record.description;
  }
}

// ---- The driver display: headway, our speed, alerts that sound, the road from above.

const HISTORY_LEN = 20;
const ALERT_WORDS = { headway: "HEADWAY", forward_collision: "BRAKE", lane_departure: "LANE" };

function showHeadway(record) {
  const el = document.getElementById("headway");
  const h = record.headway;
  const active = record.alerts.find((a) => a.kind === "headway");
  if (h && h.shown) {
    el.textContent = `${h.headway_s.toFixed(1)} s`;
    el.dataset.level = active ? active.level : h.level || "shown";
  } else {
    el.textContent = "–";
    el.dataset.level = "none";
  }
}

function showSpeed(record) {
  const v = record.ego_speed_mps;
  document.getElementById("speed").textContent = v === null || v === undefined ? "– km/h" : kmh(v);
  document.getElementById("speed-source").textContent =
    record.ego_speed_source === "lane_dashes" ? "our speed, from the lane dashes" : "our speed";
}

// Alerts stay on screen while they are on (the server holds each for its minimum time).
function showAlert(record) {
  const el = document.getElementById("alert");
  const on = record.alerts.slice().sort((a, b) => (a.level === "alert" ? -1 : 1) - (b.level === "alert" ? -1 : 1));
  el.hidden = on.length === 0;
  el.className = "alert" + (on.length && on[0].level === "advisory" ? " advisory" : "");
  el.textContent = on.map(alertWords).join(" · ");
}

function alertWords(a) {
  const word = ALERT_WORDS[a.kind] || a.kind;
  if (a.kind === "lane_departure") return a.side === "left" ? `◀ ${word}` : `${word} ▶`;
  return word;
}

function rememberAlerts(record) {
  const list = document.getElementById("alert-history");
  for (const e of record.alert_events) {
    const li = document.createElement("li");
    const t = (record.ts_ms / 1000).toFixed(1);
    li.textContent = `${t} s: ${e.kind.replace("_", " ")} ${e.level} ${e.event}` + (e.side ? ` (${e.side})` : "");
    list.prepend(li);
    while (list.children.length > HISTORY_LEN) list.lastChild.remove();
    if (e.event !== "end" && e.level === "alert") chime(e.kind);
  }
}

// Sound: browsers start audio only after a gesture, so the first click anywhere
// unlocks it; the button mutes and unmutes.
let audio = null;
let muted = false;
function chime(kind) {
  if (!audio || muted) return;
  const at = audio.currentTime;
  const tones = kind === "lane_departure" ? [440, 440] : [1320, 1320, 1320];
  tones.forEach((hz, i) => {
    const osc = audio.createOscillator();
    const gain = audio.createGain();
    osc.frequency.value = hz;
    gain.gain.setValueAtTime(0.25, at + i * 0.18);
    gain.gain.setValueAtTime(0, at + i * 0.18 + 0.12);
    osc.connect(gain).connect(audio.destination);
    osc.start(at + i * 0.18);
    osc.stop(at + i * 0.18 + 0.13);
  });
}

function setUpSound() {
  const button = document.getElementById("mute");
  const label = () => {
    button.textContent = !audio ? "sound: click to enable" : muted ? "sound off (click to unmute)" : "sound on (click to mute)";
    button.setAttribute("aria-pressed", String(muted));
  };
  document.addEventListener("click", (e) => {
    if (!audio) {
      audio = new (window.AudioContext || window.webkitAudioContext)();
      if (e.target === button) return label();
    }
    if (e.target === button) muted = !muted;
    label();
  });
  label();
}

// Footprints, metres: width across and length along the road.
const FOOTPRINTS = {
  car: [1.8, 4.5], truck: [2.5, 10], bus: [2.5, 12], person: [0.6, 0.6],
  bicycle: [0.6, 1.8], cyclist: [0.6, 1.8], motorcycle: [0.8, 2.1], motorcyclist: [0.8, 2.1],
  "traffic light": [0.4, 0.4], "stop sign": [0.8, 0.2],
};
const VIEW = { halfWidthM: 11, farM: 60 };

// The road from above: metres grid, our lane's boundaries, every placed object as a
// footprint with its id and distance, the lead in red, our car at the bottom.
function drawBirdsEye(record) {
  const canvas = document.getElementById("birdseye");
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  const px = (x) => w / 2 + (x / VIEW.halfWidthM) * (w / 2);
  const py = (z) => h - 20 - (z / VIEW.farM) * (h - 30);
  const scale = (w / 2) / VIEW.halfWidthM;
  g.fillStyle = "#222";
  g.fillRect(0, 0, w, h);
  g.strokeStyle = "#333";
  g.fillStyle = "#777";
  g.font = "11px sans-serif";
  for (let z = 10; z <= VIEW.farM; z += 10) {
    g.beginPath(); g.moveTo(0, py(z)); g.lineTo(w, py(z)); g.stroke();
    g.fillText(`${z} m`, 4, py(z) - 2);
  }
  for (const lane of record.lanes || []) {
    g.strokeStyle = lane.side.startsWith("ego") ? "#eee" : "#888";
    // An inferred boundary is no paint seen: dotted, never drawn as a line.
    g.setLineDash(lane.inferred ? [1, 5] : lane.type === "dashed" ? [6, 8] : []);
    g.beginPath();
    for (let z = 0; z <= Math.min(VIEW.farM, lane.z_range_m ? lane.z_range_m[1] : 40); z += 2) {
      const [c0, c1, c2] = lane.coeffs;
      const x = c0 + z * (c1 + z * c2);
      if (z === 0) g.moveTo(px(x), py(z)); else g.lineTo(px(x), py(z));
    }
    g.stroke();
  }
  g.setLineDash([]);
  let drawn = 0, clipped = 0;
  for (const o of record.objects) {
    if (!o.position_m) continue;
    const [x, z] = o.position_m;
    if (z < 0 || z > VIEW.farM || Math.abs(x) > VIEW.halfWidthM) continue;
    const [fw, fl] = FOOTPRINTS[o.class] || [1, 1];
    g.fillStyle = o.lead ? "#f33" : o.lane === 0 ? "#ff8" : "#4cf";
    const along = Math.max(3, py(z) - py(z + fl));
    g.fillRect(px(x) - (fw * scale) / 2, py(z) - along, fw * scale, along);
    g.fillStyle = "#eee";
    const id = o.track_id === null ? "" : `#${o.track_id} `;
    const label = `${id}${o.distance_m === null ? "" : o.distance_m.toFixed(0) + " m"}`;
    // Right of the footprint, or left of it where the canvas would cut it off.
    const right = px(x) + (fw * scale) / 2 + 3;
    const width = g.measureText(label).width;
    const at = right + width <= w - 2 ? right : Math.max(2, px(x) - (fw * scale) / 2 - 3 - width);
    g.fillText(label, at, py(z));
    if (at < 0 || at + width > w) clipped++;
    drawn++;
  }
  // Our car.
  g.fillStyle = "#6c6";
  g.fillRect(px(-0.9), py(0) + 2, 1.8 * scale, 14);
  canvas.dataset.footprints = String(drawn);
  canvas.dataset.clippedLabels = String(clipped);
}

// The chart's time line: a new source starts it afresh; the same source played
// again (a looped video, whose time goes back) continues it, so that the last 30 s
// stay on the chart.
let timeline = { source: null, offset: 0, last: 0 };

function remember(record) {
  let t = record.ts_ms / 1000;
  if (record.source !== timeline.source) {
    history = [];
    timeline = { source: record.source, offset: 0, last: t };
  } else if (t + timeline.offset < timeline.last) {
    timeline.offset = timeline.last - t + 0.04; // one frame on from the last
  }
  t += timeline.offset;
  timeline.last = t;
  const tracks = {};
  for (const o of record.objects) {
    if (o.track_id !== null && o.distance_m !== null) tracks[o.track_id] = { d: o.distance_m, ttc: o.ttc_s };
  }
  history.push({ t, tracks });
  while (history.length && history[0].t < t - WINDOW_S) history.shift();
}

function chartData(key, ids) {
  const xs = history.map((h) => h.t);
  const series = ids.map((id) => history.map((h) => (h.tracks[id] ? h.tracks[id][key] : null)));
  return [xs, ...series];
}

// A chart as wide as its column (a phone's screen, a laptop's half), never wider.
function chartWidth(el) {
  return Math.max(160, el.parentElement.clientWidth - 10);
}

function makeChart(el, ids, label) {
  const width = chartWidth(el);
  const opts = {
    width,
    height: 220,
    scales: { x: { time: false } },
    axes: [{ stroke: "#aaa", label: "time, s" }, { stroke: "#aaa", label }],
    series: [{}, ...ids.map((id, i) => ({ label: `#${id}`, stroke: COLOURS[i % COLOURS.length], width: 2, spanGaps: false }))],
  };
  el.replaceChildren();
  return new uPlot(opts, chartData(label === "m" ? "d" : "ttc", ids), el);
}

function drawCharts() {
  const seen = new Map();
  for (let i = history.length - 1; i >= 0 && seen.size < MAX_TRACKS; i--) {
    for (const id of Object.keys(history[i].tracks)) if (!seen.has(id)) seen.set(id, i);
  }
  const ids = [...seen.keys()].sort((a, b) => a - b);
  const key = ids.join(",");
  if (key !== charts.ids) {
    charts.distance = makeChart(document.getElementById("distance-chart"), ids, "m");
    charts.ttc = makeChart(document.getElementById("ttc-chart"), ids, "s");
    charts.ids = key;
  } else {
    charts.distance.setData(chartData("d", ids));
    charts.ttc.setData(chartData("ttc", ids));
  }
  document.getElementById("distance-chart").dataset.points = String(history.length * ids.length);
}

// What the source is doing, as the server says (`status` events).
function showStatus(s) {
  const status = document.getElementById("status");
  const texts = {
    starting: "starting…",
    live: "live",
    ended: "source ended",
    retrying: `source lost: ${s.error || "?"} (next try in ${Math.round(s.retry_in_s || 0)} s)`,
    failed: `source failed: ${s.error || "?"}`,
    stopped: "server stopped",
  };
  status.textContent = texts[s.state] || s.state;
  status.className = `status ${s.state === "live" ? "live" : s.state === "starting" ? "" : "down"}`;
}

function connectEvents() {
  const status = document.getElementById("status");
  const source = new EventSource("/v1/events");
  let stopped = false;
  source.addEventListener("error", () => {
    if (stopped) return;
    status.textContent = "reconnecting…";
    status.className = "status down";
  });
  source.addEventListener("status", (e) => {
    const s = JSON.parse(e.data);
    stopped = s.state === "stopped";
    if (stopped) {
      // The server is going away (a restart, say): come back to it in a while.
      source.close();
      setTimeout(() => location.reload(), 5000);
    }
    showStatus(s);
  });
  source.addEventListener("frame", (e) => {
    const record = JSON.parse(e.data);
    showObjects(record);
    showLane(record);
    showCamera(record);
    showWarnings(record);
    showDescription(record);
    showHeadway(record);
    showSpeed(record);
    showAlert(record);
    rememberAlerts(record);
    drawBirdsEye(record);
    remember(record);
    drawCharts();
  });
  source.addEventListener("stats", (e) => {
    const s = JSON.parse(e.data);
    document.getElementById("fps").textContent = `${s.fps.toFixed(1)} FPS`;
    document.getElementById("latency").textContent = `${s.latency_ms.toFixed(0)} ms behind`;
  });
}

// The charts follow the window (a phone turned, a window resized).
window.addEventListener("resize", () => {
  for (const [chart, id] of [[charts.distance, "distance-chart"], [charts.ttc, "ttc-chart"]]) {
    if (chart) chart.setSize({ width: chartWidth(document.getElementById(id)), height: 220 });
  }
});

function connectVideo() {
  const img = document.getElementById("video");
  img.onerror = () => setTimeout(() => (img.src = "/v1/video.mjpg?t=" + Date.now()), 1000);
  img.src = "/v1/video.mjpg";
}

// ---- The event clips the server keeps (serve --events): listed, played here.

const CLIP_WORDS = { headway: "headway", forward_collision: "forward collision", lane_departure: "lane departure" };
let clipNames = "";

function clipTime(utc) {
  // 20261222T165643Z -> 2026-12-22 16:56:43 UTC
  const m = /^(\d{4})(\d{2})(\d{2})T(\d{2})(\d{2})(\d{2})Z$/.exec(utc);
  return m ? `${m[1]}-${m[2]}-${m[3]} ${m[4]}:${m[5]}:${m[6]} UTC` : utc;
}

function playClip(name) {
  const player = document.getElementById("clip-player");
  player.hidden = false;
  player.src = "/v1/clips/" + encodeURIComponent(name);
  player.play().catch(() => {});
}

function showClips(clips) {
  const names = clips.map((c) => c.name).join(",");
  if (names === clipNames) return;
  clipNames = names;
  const list = document.getElementById("clips");
  list.replaceChildren();
  for (const c of clips) {
    const li = document.createElement("li");
    const button = document.createElement("button");
    button.type = "button";
    button.className = "clip";
    button.dataset.name = c.name;
    if (c.thumbnail) {
      const img = document.createElement("img");
      img.src = "/v1/clips/" + encodeURIComponent(c.thumbnail);
      img.alt = "";
      img.loading = "lazy";
      button.append(img);
    }
    const words = document.createElement("span");
    words.textContent = `${CLIP_WORDS[c.kind] || c.kind} · ${clipTime(c.utc)} · ${(c.bytes / 1048576).toFixed(1)} MB`;
    button.append(words);
    button.addEventListener("click", () => playClip(c.name));
    li.append(button);
    list.append(li);
  }
}

async function loadClips() {
  const section = document.getElementById("clips-section");
  try {
    const r = await fetch("/v1/clips", { credentials: "same-origin" });
    if (r.status === 404) {
      section.hidden = true;
      return false;
    }
    if (r.ok) {
      section.hidden = false;
      showClips((await r.json()).clips);
    }
  } catch (e) {
    // The server is away for a moment: the next poll tries again.
  }
  return true;
}

async function watchClips() {
  if (await loadClips()) setInterval(loadClips, 5000);
}

setUpSound();
connectEvents();
connectVideo();
watchClips();
