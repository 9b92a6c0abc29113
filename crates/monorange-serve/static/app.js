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
        fmt(o.closing_speed_mps, 1, "m/s"),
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

function makeChart(el, ids, label) {
  const width = Math.max(300, el.parentElement.clientWidth - 10);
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
    showWarnings(record);
    showDescription(record);
    remember(record);
    drawCharts();
  });
  source.addEventListener("stats", (e) => {
    const s = JSON.parse(e.data);
    document.getElementById("fps").textContent = `${s.fps.toFixed(1)} FPS`;
    document.getElementById("latency").textContent = `${s.latency_ms.toFixed(0)} ms behind`;
  });
}

function connectVideo() {
  const img = document.getElementById("video");
  img.onerror = () => setTimeout(() => (img.src = "/v1/video.mjpg?t=" + Date.now()), 1000);
  img.src = "/v1/video.mjpg";
}

connectEvents();
connectVideo();
