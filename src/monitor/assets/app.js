// moodcast monitor page: frames and status over the WebSocket at /ws, controls by POST
// /control (the same messages the OSC control port takes). Everything it needs is served
// by moodcast itself.
"use strict";

// What tests and curious people can read from the console.
const M = (window.moodcastMonitor = {
  connected: false,
  hello: null,
  status: null,
  framesReceived: 0,
  framesDrawn: 0,
  statusReceived: 0,
  lastControl: null,
});

let latest = null; // the newest decoded frame
let drawnSeq = -1;
const framing = { front: null, side: null }; // smoothed view bounds, metres

function $(id) {
  return document.getElementById(id);
}

function connect() {
  const ws = new WebSocket("ws://" + location.host + "/ws");
  ws.binaryType = "arraybuffer";
  ws.onopen = () => setConnection(true);
  ws.onclose = () => {
    setConnection(false);
    setTimeout(connect, 1000);
  };
  ws.onmessage = (e) => {
    if (typeof e.data === "string") {
      const m = JSON.parse(e.data);
      if (m.type === "hello") onHello(m);
      else if (m.type === "status") onStatus(m);
    } else {
      const f = decode(e.data);
      if (f) {
        latest = f;
        M.framesReceived++;
      }
    }
  };
}

function setConnection(on) {
  M.connected = on;
  const c = $("connection");
  c.textContent = on ? "live" : "disconnected";
  c.className = "badge " + (on ? "on" : "off");
}

// The frame layout of src/monitor/message.rs.
function decode(buf) {
  const dv = new DataView(buf);
  if (buf.byteLength < 20 || dv.getUint8(0) !== 70 || dv.getUint8(1) !== 1) return null;
  const joints = dv.getUint16(2, true);
  const seq = dv.getUint32(4, true);
  const time = dv.getFloat64(8, true);
  const nIn = dv.getUint8(16);
  const nOut = dv.getUint8(17);
  let off = 20;
  if (buf.byteLength < off + (nIn + nOut) * (4 + joints * 12)) return null;
  const read = (n) => {
    const bodies = [];
    for (let b = 0; b < n; b++) {
      const id = dv.getUint32(off, true);
      off += 4;
      const p = new Float32Array(joints * 3);
      for (let k = 0; k < joints * 3; k++, off += 4) p[k] = dv.getFloat32(off, true);
      bodies.push({ id, p });
    }
    return bodies;
  };
  const input = read(nIn);
  const output = read(nOut);
  return { seq, time, joints, input, output };
}

function onHello(h) {
  M.hello = h;
  $("source").textContent = h.source + " · d = " + h.delay_ms.toFixed(0) + " ms";
  const box = $("styles");
  box.textContent = "";
  for (const name of h.styles) {
    const b = document.createElement("button");
    b.type = "button";
    b.id = "style-" + name;
    b.dataset.style = name;
    b.textContent = name;
    b.disabled = !h.controls;
    b.addEventListener("click", () => control({ emotion: name }));
    box.appendChild(b);
  }
  $("intensity").disabled = !h.controls;
  $("bypass").disabled = !h.controls;
  if (!h.controls) $("control-result").textContent = "this stream cannot be steered (pass-through)";
}

function onStatus(s) {
  M.status = s;
  M.statusReceived++;
  $("st-fps").textContent = s.fps.toFixed(1) + " fps · " + s.frames + " frames";
  $("st-bodies").textContent = String(s.bodies) +
    (s.unstyled > 0 ? " (" + s.unstyled + " unstyled: " + s.unstyled_reason + ")" : "");
  $("st-drops").textContent =
    s.drops_capture + " + " + s.drops_process + " (capture → process + process → send)";
  $("st-latency").textContent =
    "p50 " + s.latency_p50_ms.toFixed(2) + " ms · p99 " + s.latency_p99_ms.toFixed(2) +
    " ms + d " + s.delay_ms.toFixed(0) + " ms";
  const style = s.style + (s.bypass ? " (bypass)" : "");
  $("st-style").textContent = style;
  $("output-style").textContent = style;
  const hasPairs = typeof s.pairs === "string" && s.pairs.length > 0;
  $("st-pairs-row").hidden = !hasPairs;
  $("st-pairs").textContent = hasPairs ? s.pairs : "";
  const c = s.control;
  $("st-control").textContent =
    c.applied + " applied · " + c.malformed + " malformed · " + c.rejected + " rejected · " +
    c.dropped + " dropped";
  const m = s.monitor;
  $("st-page").textContent =
    m.pages + " open · " + M.framesReceived + " frames here · " + m.skipped + " skipped · " +
    m.not_copied + " not copied";
  const tbody = $("st-targets").tBodies[0];
  tbody.textContent = "";
  for (const t of s.targets) {
    const tr = document.createElement("tr");
    for (const v of [t.label, t.frames, t.datagrams, t.bytes, t.send_errors, t.reason || "ok"]) {
      const td = document.createElement("td");
      td.textContent = String(v);
      tr.appendChild(td);
    }
    if (t.reason) tr.classList.add("failing");
    tbody.appendChild(tr);
  }
  const current = s.style.split(" ")[0];
  for (const b of $("styles").children) b.classList.toggle("active", b.dataset.style === current);
  const slider = $("intensity");
  if (typeof s.intensity === "number" && document.activeElement !== slider) {
    slider.value = String(s.intensity);
    $("intensity-value").textContent = s.intensity.toFixed(2);
  }
  if (typeof s.bypass === "boolean") $("bypass").checked = s.bypass;
  const hasPerformer = typeof s.performer === "string";
  for (const id of ["calibrate", "calibrate-tpose", "recentre", "mirror"]) $(id).disabled = !hasPerformer;
  $("performer-status").textContent = hasPerformer ? s.performer : "";
  $("st-performer").textContent = hasPerformer ? (s.performer || "not calibrated") : "–";
  if (typeof s.mirror === "boolean") $("mirror").checked = s.mirror;
  $("smoothing").disabled = !hasPerformer;
  const knob = $("smoothing");
  if (typeof s.smoothing === "number" && document.activeElement !== knob) {
    knob.value = String(s.smoothing);
    $("smoothing-value").textContent = s.smoothing.toFixed(2);
  }
  $("smoothing-latency").textContent =
    typeof s.smoothing_ms === "number" && s.smoothing > 0
      ? "+" + s.smoothing_ms.toFixed(0) + " ms latency (measured)"
      : (s.smoothing > 0 ? "latency: measuring…" : "");
}

async function control(message) {
  const out = $("control-result");
  try {
    const r = await fetch("/control", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(message),
    });
    const j = await r.json();
    M.lastControl = j;
    out.textContent = j.ok ? "sent " + JSON.stringify(message) : "refused: " + j.error;
  } catch (e) {
    out.textContent = "not sent: " + e;
  }
}

$("intensity").addEventListener("input", (e) => {
  $("intensity-value").textContent = Number(e.target.value).toFixed(2);
});
$("intensity").addEventListener("change", (e) => control({ intensity: Number(e.target.value) }));
$("bypass").addEventListener("change", (e) => control({ bypass: e.target.checked }));
$("calibrate").addEventListener("click", () => control({ calibrate: "stand" }));
$("calibrate-tpose").addEventListener("click", () => control({ calibrate: "tpose" }));
$("recentre").addEventListener("click", () => control({ recentre: true }));
$("mirror").addEventListener("change", (e) => control({ mirror: e.target.checked }));
$("smoothing").addEventListener("input", (e) => {
  $("smoothing-value").textContent = Number(e.target.value).toFixed(2);
});
$("smoothing").addEventListener("change", (e) => control({ smoothing: Number(e.target.value) }));

// Screen coordinates of a world point (metres): front, the camera at the sensor looking
// at the performer (their left on screen right); side, the performer's right side, facing
// the sensor is screen right. The same as render's views with a heading of 0.
function project(view, p, k) {
  const x = p[k], y = p[k + 1], z = p[k + 2];
  return view === "front" ? [-x, y] : [-z, y];
}

// The bounds of every body of the frame (input and output share them), smoothed so that
// the picture does not jump; grows at once when someone leaves the frame.
function updateFraming(view, f) {
  let lo = Infinity, hi = -Infinity, bottom = Infinity, top = -Infinity;
  for (const b of f.input.concat(f.output)) {
    for (let k = 0; k < b.p.length; k += 3) {
      if (!Number.isFinite(b.p[k]) || !Number.isFinite(b.p[k + 1]) || !Number.isFinite(b.p[k + 2])) continue;
      const [u, y] = project(view, b.p, k);
      lo = Math.min(lo, u);
      hi = Math.max(hi, u);
      bottom = Math.min(bottom, y);
      top = Math.max(top, y);
    }
  }
  if (!Number.isFinite(lo)) return framing[view];
  const want = { lo: lo - 0.4, hi: hi + 0.4, bottom: bottom - 0.1, top: top + 0.25 };
  const cur = framing[view];
  if (!cur) return (framing[view] = want);
  const a = 0.08;
  for (const key of ["lo", "bottom"]) cur[key] = Math.min(want[key], cur[key] + a * (want[key] - cur[key]));
  for (const key of ["hi", "top"]) cur[key] = Math.max(want[key], cur[key] + a * (want[key] - cur[key]));
  return cur;
}

function fitCanvas(c) {
  const r = window.devicePixelRatio || 1;
  const w = Math.round(c.clientWidth * r), h = Math.round(c.clientHeight * r);
  if (c.width !== w || c.height !== h) {
    c.width = w;
    c.height = h;
  }
  return r;
}

function drawView(canvas, view, bodies, box) {
  const h = M.hello;
  const r = fitCanvas(canvas);
  const g = canvas.getContext("2d");
  g.fillStyle = h.colors.background;
  g.fillRect(0, 0, canvas.width, canvas.height);
  if (!box) return;
  const W = canvas.width, H = canvas.height;
  const s = Math.min(W / (box.hi - box.lo), H / (box.top - box.bottom));
  const cu = (box.lo + box.hi) / 2, cy = (box.bottom + box.top) / 2;
  const px = (u, y) => [W / 2 + (u - cu) * s, H / 2 - (y - cy) * s];
  // The ground: the lowest point of the framing.
  const [, gy] = px(0, box.bottom + 0.1);
  g.strokeStyle = h.colors.ground;
  g.lineWidth = 1 * r;
  g.beginPath();
  g.moveTo(0, gy);
  g.lineTo(W, gy);
  g.stroke();
  g.lineCap = "round";
  for (const b of bodies) {
    const pt = (j) => {
      const k = 3 * j;
      if (!Number.isFinite(b.p[k]) || !Number.isFinite(b.p[k + 1]) || !Number.isFinite(b.p[k + 2])) return null;
      const [u, y] = project(view, b.p, k);
      return px(u, y);
    };
    g.lineWidth = 4 * r;
    for (const [a, c] of h.skeleton.bones) {
      const pa = pt(a), pc = pt(c);
      if (!pa || !pc) continue;
      g.strokeStyle = h.colors.parts[h.skeleton.parts[c]];
      g.beginPath();
      g.moveTo(pa[0], pa[1]);
      g.lineTo(pc[0], pc[1]);
      g.stroke();
    }
    for (let j = 0; j < h.skeleton.joints; j++) {
      const p = pt(j);
      if (!p) continue;
      g.fillStyle = h.colors.parts[h.skeleton.parts[j]];
      g.beginPath();
      g.arc(p[0], p[1], 3.5 * r, 0, 2 * Math.PI);
      g.fill();
    }
  }
  g.fillStyle = h.colors.muted;
  g.font = 11 * r + "px system-ui, sans-serif";
  g.fillText(bodies.length + (bodies.length === 1 ? " body" : " bodies"), 6 * r, 14 * r);
}

function draw() {
  requestAnimationFrame(draw);
  const f = latest;
  if (!f || !M.hello || f.seq === drawnSeq) return;
  drawnSeq = f.seq;
  for (const view of ["front", "side"]) {
    const box = updateFraming(view, f);
    drawView($("input-" + view), view, f.input, box);
    drawView($("output-" + view), view, f.output, box);
  }
  M.framesDrawn++;
}

connect();
requestAnimationFrame(draw);
