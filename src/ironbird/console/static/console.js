// ironbird operator console: the page's logic (no build step; uPlot is the only library).
"use strict";
const TOKEN = new URLSearchParams(location.search).get("token");
const q = (p) => (TOKEN ? p + (p.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN) : p);
const $ = (id) => document.getElementById(id);
const HISTORY_S = 10;
let META = null, WS = null, paused = false, lastEvents = 0, lastEventsLoad = 0, alarmTimer = null;
const plots = [];  // {keys, u, data, el}
const healthPrev = {};

function fmt(v, d) { return v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d); }

async function api(path, body) {
  const r = await fetch(q(path), body === undefined ? {} : {
    method: "POST", headers: {"content-type": "application/json"}, body: JSON.stringify(body)});
  let j = {}; try { j = await r.json(); } catch (e) { j = {ok: false, message: "HTTP " + r.status}; }
  return j;
}

// ---- layout ---------------------------------------------------------------------------------------
const LAMPS = [  // [label, status bits, bad]
  ["endstop", ["rod_endstop", "surface_endstop"], false],
  ["stick", ["stick"], false],
  ["saturation", ["voltage_saturated", "current_saturated"], false],
  ["safe state", null, true],
  ["brake", ["brake"], false],
  ["non-finite reset", ["nonfinite_reset"], true],
];
function bitsOf(names) {
  let m = 0; for (const [n, v] of META.status_bits) if (names.includes(n)) m |= v; return m;
}
function buildTiles() {
  const box = $("tiles"); box.innerHTML = "";
  META.actuators.forEach((a, i) => {
    const d = document.createElement("div"); d.className = "tile"; d.id = "tile-" + a.name;
    d.innerHTML = `<h4>${a.name} <span class="lvl">${a.level}</span></h4><table>
      <tr><td>rod x / cmd</td><td class="v" data-sig="x">–</td><td class="v" data-sig="x_cmd">–</td><td>mm</td></tr>
      <tr><td>surface β / cmd</td><td class="v" data-sig="beta">–</td><td class="v" data-sig="beta_cmd">–</td><td>deg</td></tr>
      <tr><td>rod force</td><td class="v" data-sig="force" colspan="2">–</td><td>kN</td></tr>
      <tr><td>q current</td><td class="v" data-sig="iq" colspan="2">–</td><td>A</td></tr>
      <tr><td>winding T</td><td class="v" data-sig="tw" colspan="2">–</td><td>°C</td></tr>
      <tr><td>DC power</td><td class="v" data-sig="power" colspan="2">–</td><td>W</td></tr></table>
      <div class="lamps">${LAMPS.map(([l, , bad]) => `<span class="lamp${bad ? " bad" : ""}" data-lamp="${l}">${l}</span>`).join("")}</div>
      <div class="faults" data-sig="faults"></div>`;
    box.appendChild(d);
  });
  const sb = $("servo-tiles"); sb.innerHTML = "";
  META.servos.forEach((s) => {
    const d = document.createElement("div"); d.className = "tile"; d.id = "tile-" + s;
    d.innerHTML = `<h4>${s} <span class="lvl">servo</span></h4><table>
      <tr><td>x / cmd</td><td class="v" data-sig="x">–</td><td class="v" data-sig="x_cmd">–</td><td>mm</td></tr>
      <tr><td>power</td><td class="v" data-sig="power" colspan="2">–</td><td>W</td></tr></table>`;
    sb.appendChild(d);
  });
}
function faultText(vals) {
  const out = [];
  META.fault_inputs.forEach((inp, j) => {
    const v = vals[j]; if (!v) return;
    if (inp === "backlash_fault") out.push(v === 1 ? "MTBCKL on" : v === 2 ? "REBCKL on" : `backlash_fault ${v}`);
    else if (inp === "switch_open") out.push(`MBDO switch ${v}`);
    else if (inp === "tts_onset") out.push("EMTTS on");
    else { const f = META.faults.find((x) => x.input === inp); out.push(`${f ? f.code : inp} ${v.toFixed(3)}`); }
  });
  return out.join(", ");
}
function setText(el, t) { if (el && el.textContent !== t) el.textContent = t; }
function updateTiles(t) {
  if (!t.emas) return;
  const deg = 180 / Math.PI;
  t.emas.forEach((e, i) => {
    const d = $("tile-" + META.actuators[i].name); if (!d) return;
    const s = (k, v) => setText(d.querySelector(`[data-sig="${k}"]`), v);
    s("x", fmt(e.x * 1e3, 2)); s("x_cmd", fmt(e.x_cmd * 1e3, 2));
    s("beta", fmt(e.beta * deg, 2)); s("beta_cmd", fmt(e.beta_cmd * deg, 2));
    s("force", fmt(e.force * 1e-3, 2)); s("iq", fmt(e.iq, 2)); s("tw", fmt(e.tw - 273.15, 1));
    s("power", fmt(e.power, 0)); s("faults", faultText(e.faults));
    LAMPS.forEach(([l, bits]) => {
      const on = bits === null ? t.safe : (e.status & bitsOf(bits)) !== 0;
      d.querySelector(`[data-lamp="${l}"]`).classList.toggle("on", on);
    });
  });
  (t.servos || []).forEach((s, j) => {
    const d = $("tile-" + META.servos[j]); if (!d) return;
    setText(d.querySelector('[data-sig="x"]'), fmt(s.x * 1e3, 2));
    setText(d.querySelector('[data-sig="x_cmd"]'), fmt(s.x_cmd * 1e3, 2));
    setText(d.querySelector('[data-sig="power"]'), fmt(s.power, 0));
  });
  setText($("rig-time"), fmt(t.t, 2)); setText($("frame"), String(t.frame));
}

// ---- health ---------------------------------------------------------------------------------------
const HEALTH_ROWS = [
  ["TET per frame mean / p99 / max (5 s) [us]", (h) => `${fmt(h.tet_frame_us.mean, 1)} / ${fmt(h.tet_frame_us.p99, 1)} / ${fmt(h.tet_frame_us.max, 1)}`],
  ["TET per step mean / p99 / max [us]", (h) => h.tet_step_us ? `${fmt(h.tet_step_us.mean, 3)} / ${fmt(h.tet_step_us.p99, 3)} / ${fmt(h.tet_step_us.max, 3)}` : "–"],
  ["wake-up lateness p99 / max [us]", (h) => `${fmt(h.lateness_us.p99, 1)} / ${fmt(h.lateness_us.max_all, 1)}`],
  ["CPU share of the loop", (h) => h.cpu_share === null ? "–" : fmt(100 * h.cpu_share, 1) + " %"],
  ["overruns", (h) => fmt(h.overruns, 0), "overruns"],
  ["skipped frames", (h) => fmt(h.skipped, 0), "skipped"],
  ["link received / sent", (h) => h.link ? `${fmt(h.link_received, 0)} / ${fmt(h.link_sent, 0)}` : "no link"],
  ["link lost / late", (h) => h.link ? `${fmt(h.link_lost, 0)} / ${fmt(h.link_late, 0)}` : "–", "link_lost"],
  ["link malformed / foreign", (h) => h.link ? `${fmt(h.link_malformed, 0)} / ${fmt(h.link_foreign, 0)}` : "–", "link_malformed"],
  ["link input age mean / max [us] (peer stamp → applied)", (h) => h.link ? `${fmt(h.link_age_mean_ns / 1e3, 0)} / ${fmt(h.link_age_max_ns / 1e3, 0)}` : "–"],
  ["safe-state entries", (h) => h.link ? fmt(h.link_safe_entries, 0) : "–", "link_safe_entries"],
  ["commands accepted / refused (loop) / refused (console)", (h) => `${fmt(h.commands_accepted, 0)} / ${fmt(h.commands_refused, 0)} / ${h.console_refused}`, "commands_refused"],
  ["telemetry frames read / lost by the console", (h) => `${h.frames_read} / ${h.telemetry_lost}`, "telemetry_lost"],
];
function buildHealth() {
  $("health").innerHTML = HEALTH_ROWS.map(([l], i) => `<tr id="h-${i}"><td>${l}</td><td class="v"></td></tr>`).join("");
}
function updateHealth(h) {
  HEALTH_ROWS.forEach(([, f, key], i) => {
    const tr = $("h-" + i); setText(tr.children[1], f(h));
    if (key) {
      const v = h[key]; if (healthPrev[key] !== undefined && v > healthPrev[key]) { tr.classList.add("alarmed"); alarm(`${key}: ${healthPrev[key]} → ${v}`); }
      healthPrev[key] = v;
    }
  });
}
function alarm(text) {
  const b = $("alarm-banner"); b.textContent = "ALARM " + text; b.classList.remove("hidden");
  clearTimeout(alarmTimer); alarmTimer = setTimeout(() => b.classList.add("hidden"), 8000);
}
let histFrame = null, histStep = null;
function histPlot(el, title) {
  return new uPlot({width: 330, height: 150, legend: {show: false}, scales: {x: {time: false}},
    series: [{}, {label: title, stroke: "#1565c0", fill: "#1565c033", paths: uPlot.paths.stepped({align: 1})}],
    axes: [{}, {size: 50}]}, [[0, 1], [0, 0]], el);
}
function updateHists(h) {
  if (!histFrame) histFrame = histPlot($("hist-frame"), "frames");
  if (!histStep) histStep = histPlot($("hist-step"), "steps");
  const f = h.tet_frame; let last = f.counts.length - 1; while (last > 0 && f.counts[last] === 0) last--;
  histFrame.setData([f.edges_us.slice(0, last + 2), f.counts.slice(0, last + 1).concat([0])]);
  if (h.tet_step && h.tet_step.counts) histStep.setData([h.tet_step.edges_us, h.tet_step.counts.concat([0])]);
}

// ---- plots ------------------------------------------------------------------------------------------
function signalChoices() {
  const sel = $("p-signal"); sel.innerHTML = "";
  META.ema_signals.forEach((s, i) => sel.add(new Option(`${s} [${META.ema_units[i]}]`, s)));
  const bus = META.bus_signals || [];
  if (META.dc_network) bus.forEach(([b, u]) => sel.add(new Option(`DC bus: ${b} [${u}]`, "bus:" + b)));
  const un = $("p-unit");
  META.actuators.forEach((a) => un.add(new Option(a.name, a.name)));
  const ra = $("rec-actuator");
  META.actuators.forEach((a) => ra.add(new Option(a.name, a.name)));
  const rs = $("rec-signals");
  const frameHz = Math.round(1 / META.period_s), stepHz = Math.round(META.step_rate_hz);
  $("rec-rate").options[0].text = `frame rate (${frameHz} Hz), every actuator`;
  $("rec-rate").options[1].text = `step rate (${stepHz / 1000} kHz), one actuator`;
  rs.innerHTML = META.ema_signals.map((s) => `<label><input type="checkbox" value="${s}"${["rod_position_m", "position_cmd_m", "surface_angle_rad", "rod_force_n", "i_q_a"].includes(s) ? " checked" : ""}> ${s}</label>`).join("")
    + (META.dc_network ? "<br>" + bus.map(([b]) => `<label><input type="checkbox" class="bus" value="${b}"> ${b}</label>`).join("") : "")
    + `<br><span class="hint">to Parquet with units; at the step rate only the actuator's outputs (not its inputs, not the bus)</span>`;
  const rateHint = () => { ra.disabled = $("rec-rate").value !== "step"; };
  $("rec-rate").onchange = rateHint; rateHint();
}
function subscribe() {
  if (WS && WS.readyState === 1) WS.send(JSON.stringify({subscribe: plots.flatMap((p) => p.keys)}));
}
function addPlot(sig, unit) {
  const isBus = sig.startsWith("bus:");
  const names = isBus ? ["DC bus"] : unit === "__all__" ? META.actuators.map((a) => a.name) : [unit];
  const keys = isBus ? [sig.slice(4)] : names.map((n) => `${n}.${sig}`);
  const unitOf = isBus ? (META.bus_signals.find((b) => b[0] === sig.slice(4)) || [, ""])[1]
    : META.ema_units[META.ema_signals.indexOf(sig)];
  const el = document.createElement("div"); el.className = "plot";
  const close = document.createElement("button"); close.textContent = "×"; close.className = "close"; el.appendChild(close);
  $("plots").appendChild(el);
  const palette = ["#1565c0", "#c62828", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#5d4037", "#ad1457", "#283593", "#9e9d24", "#00695c", "#4527a0", "#d84315", "#37474f"];
  const u = new uPlot({title: (isBus ? sig.slice(4) : sig) + " [" + unitOf + "]", width: 560, height: 230,
    scales: {x: {time: false}}, legend: {live: false},
    series: [{label: "rig time s"}, ...names.map((n, i) => ({label: n, stroke: palette[i % palette.length], width: 1}))],
    cursor: {drag: {x: true, y: false}}}, [[], ...names.map(() => [])], el);
  const p = {keys, u, data: [[], ...names.map(() => [])], el};
  plots.push(p);
  close.onclick = () => { u.destroy(); el.remove(); plots.splice(plots.indexOf(p), 1); subscribe(); };
  subscribe();
}
let chartOffset = 0;
function updatePlots(chart) {
  // the server sends the samples of every subscribed key, in the order of `plots`
  if (!chart || !chart.t.length) return;
  let off = 0;
  for (const p of plots) {
    p.data[0].push(...chart.t);
    for (let i = 0; i < p.keys.length; i++) p.data[i + 1].push(...(chart.y[off + i] || chart.t.map(() => null)));
    off += p.keys.length;
    const tmin = p.data[0][p.data[0].length - 1] - HISTORY_S;
    let cut = 0; while (cut < p.data[0].length && p.data[0][cut] < tmin) cut++;
    if (cut) p.data.forEach((a) => a.splice(0, cut));
    if (!paused) p.u.setData(p.data, true);
  }
}

// ---- faults and recorder -------------------------------------------------------------------------
function faultControls() {
  const a = $("f-actuator"); META.actuators.forEach((x) => a.add(new Option(x.name, x.name)));
  const f = $("f-fault"); META.faults.forEach((x) => f.add(new Option(`${x.code} (${x.name})`, x.code)));
  const hint = () => {
    const x = META.faults.find((y) => y.code === f.value);
    $("f-range").textContent = `${x.input}: ${x.min} … ${x.max}${x.whole ? " (whole)" : ""}${x.ramp ? ", ramp allowed" : ", step only"}`;
  };
  f.onchange = hint; hint();
  $("fault-form").onsubmit = async (ev) => {
    ev.preventDefault();
    const body = {kind: "set", actuator: a.value, fault: f.value, value: $("f-value").value.trim(),
      onset: $("f-onset-mode").value === "now" ? "now" : $("f-onset").value.trim(),
      ramp_s: $("f-shape").value === "ramp" ? $("f-ramp").value.trim() : 0};
    showMsg("fault-msg", await api("api/command", body));
    loadEvents();
  };
  $("f-clear").onclick = async () => { showMsg("fault-msg", await api("api/command", {kind: "clear"})); loadEvents(); };
  $("rec-start").onclick = async () => {
    const sigs = [...document.querySelectorAll("#rec-signals input:not(.bus):checked")].map((c) => c.value);
    const bus = [...document.querySelectorAll("#rec-signals input.bus:checked")].map((c) => c.value);
    const rate = $("rec-rate").value;
    const keys = rate === "step"
      ? sigs.filter((s) => META.probe_signals.includes(s)).map((s) => `${$("rec-actuator").value}.${s}`)
      : META.actuators.flatMap((x) => sigs.map((s) => `${x.name}.${s}`)).concat(bus);
    const r = await api("api/record/start", {signals: keys, rate});
    showMsg("rec-msg", r.ok ? {ok: true, message: `recording ${r.signals.length} signals at ${r.rate_hz} Hz to ${r.path}`} : r);
    if (r.ok) { $("rec-start").disabled = true; $("rec-stop").disabled = false; }
    loadEvents();
  };
  $("rec-stop").onclick = async () => {
    const r = await api("api/record/stop", {});
    showMsg("rec-msg", r.ok ? {ok: true, message: `wrote ${r.path}: ${r.rows} rows (${r.frames} frames) at ${r.rate_hz} Hz, ${r.signals.length} signals, sequence gaps ${r.sequence_gaps}`} : r);
    $("rec-start").disabled = false; $("rec-stop").disabled = true;
    loadEvents();
  };
}
function showMsg(id, r) { const m = $(id); m.textContent = (r.ok ? "✔ " : "✘ ") + r.message; m.className = "msg " + (r.ok ? "ok" : "err"); }
async function loadEvents() {
  const ev = await (await fetch(q("api/events"))).json();
  lastEvents = ev.length;
  const tb = document.querySelector("#events tbody");
  tb.innerHTML = ev.slice(-200).reverse().map((e) => {
    const cls = e.kind === "alarm" ? "alarm" : (e.result || "").startsWith("refused") ? "refused" : "";
    return `<tr class="${cls}"><td>${e.wall_time}</td><td>${fmt(e.rig_time_s, 3)}</td><td>${e.kind}${e.command ? ": " + e.command : ""}</td><td>${e.actuator || ""}</td><td>${e.fault || ""}</td><td>${e.value ?? ""}${e.ramp_s ? " (ramp " + e.ramp_s + " s)" : ""}${e.onset_s != null ? " @" + e.onset_s + " s" : ""}</td><td>${e.origin || ""}</td><td>${[e.result, e.message].filter(Boolean).join(": ")}${e.frame != null ? " (frame " + e.frame + ")" : ""}</td></tr>`;
  }).join("");
}

// ---- the live channel --------------------------------------------------------------------------------
function connect() {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + q(location.pathname.replace(/\/[^/]*$/, "/") + "ws");
  WS = new WebSocket(url);
  WS.onopen = () => subscribe();
  WS.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === "hello") {
      if (!META) { META = msg.meta; $("rig").textContent = META.rig; buildTiles(); buildHealth(); signalChoices(); faultControls(); addPlot("surface_angle_rad", "__all__"); loadEvents(); }
      updateHists(msg.hist); return;
    }
    const rs = $("run-state"); rs.textContent = msg.running ? "running" : "loop ended"; rs.className = "pill " + (msg.running ? "running" : "ended");
    updateTiles(msg.tiles); updateHealth(msg.health); updatePlots(msg.chart);
    if (msg.hist) updateHists(msg.hist);
    if (msg.events !== lastEvents && performance.now() - lastEventsLoad > 1000) { lastEventsLoad = performance.now(); loadEvents(); }
  };
  WS.onclose = () => { const rs = $("run-state"); rs.textContent = "disconnected"; rs.className = "pill ended"; setTimeout(connect, 2000); };
}
$("p-add").onclick = () => addPlot($("p-signal").value, $("p-unit").value);
$("p-pause").onclick = () => { paused = !paused; $("p-pause").textContent = paused ? "Resume" : "Pause"; if (!paused) plots.forEach((p) => p.u.setData(p.data, true)); };
connect();
