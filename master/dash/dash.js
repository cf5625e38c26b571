// master/dash/dash.js: polls the master's JSON API once a second and redraws the tables and the
// latest stitched frame of each job. No library; text goes in with textContent, never as HTML.
"use strict";

const POLL_MS = 1000;
const MAX_FRAMES = 6;          // previews shown: the newest jobs that wrote a frame

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function duration(s) {
  if (s === null || s === undefined) return "unknown";
  s = Math.round(s);
  const h = Math.floor(s / 3600), m = Math.floor(s / 60) % 60, sec = s % 60;
  return (h ? h + "h " : "") + (h || m ? m + "m " : "") + sec + "s";
}

// A UTC ISO time in the viewer's time zone, to the second: the time alone if it is today.
function when(iso) {
  if (!iso) return "";
  const d = new Date(iso), now = new Date();
  const p = n => String(n).padStart(2, "0");
  const time = p(d.getHours()) + ":" + p(d.getMinutes()) + ":" + p(d.getSeconds());
  return d.toDateString() === now.toDateString() ? time
    : d.getFullYear() + "-" + p(d.getMonth() + 1) + "-" + p(d.getDate()) + " " + time;
}

function eta(j) {
  if (j.state !== "running" && j.state !== "queued") return "";
  return j.no_workers ? "no workers" : duration(j.eta);
}

function stateCell(state) {
  return el("td", {class: "state " + state}, state);
}

// The bar's width goes through the CSSOM: the page's CSP forbids inline style attributes.
function progress(done, total) {
  const fillBar = el("span", {});
  fillBar.style.width = (total ? 100 * done / total : 0) + "%";
  return el("td", {}, el("span", {class: "bar"}, fillBar), done + " / " + total);
}

function fill(table, rows, empty, columns) {
  const body = table.tBodies[0];
  body.replaceChildren(...(rows.length ? rows : [el("tr", {}, el("td", {colspan: columns, class: "muted"}, empty))]));
}

// Pause or resume, and cancel, for a job that has not ended; each POSTs and redraws at once.
function actions(j) {
  const td = el("td", {class: "actions"});
  if (j.state !== "queued" && j.state !== "running") return td;
  const act = (label, what) => {
    const b = el("button", {type: "button", "data-action": what}, label);
    b.addEventListener("click", async () => {
      b.disabled = true;
      const r = await apiPost("/api/jobs/" + j.id + "/" + what).catch(() => null);
      if (!r || !r.ok) document.getElementById("status").textContent = what + " of job " + j.id + " failed";
      poll(true);
    });
    return b;
  };
  td.append(j.paused ? act("resume", "resume") : act("pause", "pause"), act("cancel", "cancel"));
  return td;
}

function drawJobs(jobs) {
  const rows = jobs.slice().reverse().map(j => el("tr", {"data-job": j.id},
    el("td", {}, j.id), stateCell(j.paused ? "paused" : j.state), el("td", {}, j.priority),
    el("td", {class: "wrap"}, j.scene), progress(j.frames_done, j.frames_total),
    el("td", {class: "wrap"}, j.state === "running" ? j.frame + " (" + j.tiles_done + "/" + j.tiles_total + " tiles)" : ""),
    el("td", {}, eta(j)),
    el("td", {}, j.error === null || j.error === undefined ? "" : j.error.toPrecision(3)),
    el("td", {}, when(j.submitted)),
    el("td", {}, j.elapsed === null ? "" : duration(j.elapsed)),
    el("td", {class: "wrap"}, j.output), el("td", {class: "wrap"}, j.message), actions(j)));
  fill(document.getElementById("jobs"), rows, "no jobs yet", 13);
}

function drawWorkers(workers) {
  const rows = workers.map(w => el("tr", {"data-worker": w.name},
    el("td", {}, w.name), stateCell(w.state), el("td", {}, w.cores), el("td", {}, w.threads),
    el("td", {}, w.tiles_done), el("td", {}, w.tiles_inflight), el("td", {}, w.failures),
    el("td", {}, duration(w.last_seen) + " ago"), el("td", {}, w.host),
    el("td", {}, w.host ? w.load.map(x => x.toFixed(2)).join(" ") : ""),
    el("td", {}, w.mem_total ? (w.mem_free / 1073741824).toFixed(1) + " / " + (w.mem_total / 1073741824).toFixed(1) + " GiB" : "")));
  fill(document.getElementById("workers"), rows, "no workers yet", 11);
}

// One figure per recent job with a written frame; the image URL changes with frames_done, so a
// new frame is fetched as soon as it is written and not before.
const shown = new Map();
function drawFrames(jobs) {
  const box = document.getElementById("frames");
  const recent = jobs.filter(j => j.frames_done > 0).slice(-MAX_FRAMES).reverse();
  const keep = new Set(recent.map(j => j.id));
  for (const [id, fig] of shown) if (!keep.has(id)) { fig.remove(); shown.delete(id); }
  for (const j of recent) {
    let fig = shown.get(j.id);
    if (!fig) {
      fig = el("figure", {"data-job": j.id}, el("img", {alt: "latest frame of job " + j.id}), el("figcaption", {}));
      fig.querySelector("img").addEventListener("error", () => { fig.hidden = true; });
      fig.querySelector("img").addEventListener("load", () => { fig.hidden = false; });
      shown.set(j.id, fig);
    }
    const src = "/api/jobs/" + j.id + "/latest.png?done=" + j.frames_done;
    const img = fig.querySelector("img");
    if (img.getAttribute("src") !== src) img.setAttribute("src", src);
    fig.querySelector("figcaption").textContent =
      "job " + j.id + " (" + j.state + "), " + j.frames_done + " of " + j.frames_total + " frames";
    box.append(fig);
  }
  const none = box.querySelector("p");
  if (recent.length && none) none.remove();
}

// Every POST the page makes goes through here (job buttons included): the master refuses a POST
// without this header, which a page of another site cannot add without a CORS preflight, and
// the master grants none (see master/http.c, rule 4).
function apiPost(path) {
  return fetch(path, {method: "POST", headers: {"X-STF-Request": "1"}});
}

// once: a redraw after a button, outside the polling chain.
async function poll(once) {
  const status = document.getElementById("status");
  try {
    const [jr, wr] = await Promise.all([fetch("/api/jobs"), fetch("/api/workers")]);
    if (!jr.ok || !wr.ok) throw new Error("HTTP " + (jr.ok ? wr.status : jr.status));
    const jobs = await jr.json(), workers = await wr.json();
    drawJobs(jobs);
    drawWorkers(workers);
    drawFrames(jobs);
    status.textContent = "updated " + new Date().toLocaleTimeString();
  } catch (e) {
    status.textContent = "master unreachable (" + e.message + ")";
  }
  if (!once) setTimeout(poll, POLL_MS);
}

poll();
