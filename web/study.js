// The supervisor's page of a user study (docs/study.md "Server"): choose or create a study,
// enroll and choose participants, start / stop / abort trials, mark outcomes, write notes,
// and watch the tablet live (a websocket observer: it never asks for the controller lease).

import { readFrame, send } from "./messages.js";
import { onPress } from "./press.js";

const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.querySelector(`[data-testid="${id}"]`);
const POLL_MS = 500;
let last = null;          // the latest desk state
let lastAt = 0;           // performance.now() when it arrived

function say(text) { $("study-message").textContent = text || ""; }

async function api(action, body) {
  const url = `study/api/${action}?token=${encodeURIComponent(token)}`;
  try {
    const response = body === undefined
      ? await fetch(url, { cache: "no-store" })
      : await fetch(url, { method: "POST", body: JSON.stringify(body),
                           headers: { "Content-Type": "application/json" } });
    const data = await response.json();
    if (!response.ok) { say(data.error || `refused (${response.status})`); return null; }
    return data;
  } catch (error) {
    say("The server cannot be reached.");
    return null;
  }
}

async function act(action, body = {}) {
  const state = await api(action, body);
  if (state) { say(""); show(state); }
  return state;
}

function lastEnded() {
  const ended = (last?.trials || []).filter((t) => t.status === "done");
  return ended.length ? ended[ended.length - 1] : null;
}

function running() { return (last?.trials || []).find((t) => t.status === "running") || null; }

function button(testid, text, action) {
  const b = document.createElement("button");
  b.dataset.testid = testid;
  b.textContent = text;
  onPress(b, action);
  return b;
}

function show(state) {
  last = state;
  lastAt = performance.now();
  $("study-name").textContent = state.study ? state.study.name : "none yet";
  const studies = $("studies");
  studies.replaceChildren(...state.studies.map((name) => {
    const b = button(`study-${name}`, name, () => act("select", { study: name }));
    b.setAttribute("aria-pressed", String(state.study?.name === name));
    return b;
  }));
  const people = $("participants");
  people.replaceChildren(...(state.participants || []).map((p) => {
    const b = button(`participant-${p.code}`, `${p.code} (${p.done}/${p.total})`,
      () => act("choose", { code: p.code }));
    b.setAttribute("aria-pressed", String(state.participant === p.code));
    return b;
  }));
  const rows = (state.trials || []).map((t) => {
    const tr = document.createElement("tr");
    tr.dataset.testid = `trial-row-${t.id}`;
    tr.dataset.status = t.status;
    const cells = [t.position + 1 + (t.attempt > 1 ? ` (${t.attempt})` : ""), t.condition, t.task,
      t.repetition, t.status, t.outcome ? `${t.outcome} (${t.outcome_source})` : "",
      t.time_s == null ? "" : t.time_s.toFixed(1)];
    for (const [i, value] of cells.entries()) {
      const td = document.createElement("td");
      td.textContent = String(value);
      if (i === 5 && t.outcome) td.dataset.outcome = t.outcome;
      tr.append(td);
    }
    return tr;
  });
  $("trials").querySelector("tbody").replaceChildren(...rows);
  const tablet = state.tablet || {};
  const task = tablet.task;
  let words = "Choose a participant.";
  if (tablet.questionnaire) words = `Questionnaire on ${tablet.questionnaire.condition} on the tablet.`;
  else if (tablet.done) words = `${state.participant} has done every trial.`;
  else if (task) {
    words = `${task.running ? "Running" : "Next"}: ${task.text} (${task.condition}, ` +
      `${task.screen} screen, repetition ${task.repetition} of ${task.repetitions})`;
  }
  $("trial-current").textContent = words;
  const auto = state.auto;
  $("trial-auto").textContent = !auto ? "" : auto.missing
    ? "Automatic success: the task's object is not in the scene (not on the physics backend?)."
    : auto.met ? "Automatic success: the rule is met." : "Automatic success: not met yet.";
  tick();
}

function tick() {
  const task = last?.tablet?.task;
  const timer = $("trial-timer");
  if (!task || !task.running || task.elapsed_s == null) {
    timer.textContent = task ? "0.0 s" : "–";
    return;
  }
  const seconds = task.elapsed_s + (performance.now() - lastAt) / 1000;
  timer.textContent = `${seconds.toFixed(1)} s`;
}

function outcome(value) {
  if (running()) return act("stop", { outcome: value });
  const trial = lastEnded();
  if (!trial) { say("No trial has ended yet."); return null; }
  return act("mark", { trial: trial.id, outcome: value });
}

function wire() {
  onPress($("trial-start"), () => act("start"));
  onPress($("trial-stop"), () => act("stop"));
  onPress($("trial-abort"), () => act("abort"));
  onPress($("trial-success"), () => outcome("success"));
  onPress($("trial-failure"), () => outcome("failure"));
  onPress($("enroll"), async () => {
    const input = $("participant-code");
    if (await act("enroll", { code: input.value })) input.value = "";
  });
  onPress($("note-add"), async () => {
    const text = $("note-text");
    if (await act("note", { text: text.value })) text.value = "";
  });
  onPress($("study-create"), async () => {
    const plan = $("study-plan");
    if (await act("create", { plan: plan.value })) plan.value = "";
  });
}

async function poll() {
  const state = await api("state");
  if (state) show(state);
  setTimeout(poll, POLL_MS);
}

// -- the tablet, live ------------------------------------------------------------------------

const MODE_WORDS = { synergy_absolute: "Synergy abs.", synergy_relative: "Synergy rel.",
  fingertips: "Fingertips", axes: "Axes", arm: "Arm" };

function chip(testid, text, level) {
  const el = $(testid);
  el.textContent = text;
  el.dataset.level = level || "";
}

function live(frame) {
  chip("live-mode", `screen ${MODE_WORDS[frame.mode] || "–"}`);
  chip("live-interlock", frame.interlock ? "interlock held" : "interlock off",
    frame.interlock ? "ok" : "");
  chip("live-robot", `robot ${frame.robot}`, frame.robot === "ok" ? "ok" : "warn");
  chip("live-gestures", `gestures ${(frame.gestures || []).length}`);
  const palm = frame.palm;
  chip("live-palm", palm ? `palm ${palm.map((v) => v.toFixed(3)).join(", ")} m` : "palm –");
  const ik = frame.ik;
  chip("live-ik", ik ? (ik.ok ? "IK ok" : `IK: ${ik.detail || "failed"}`) : "IK –",
    ik && !ik.ok ? "warn" : "");
}

function watch() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.onopen = () => {
    const hello = send.hello({ width: innerWidth, height: innerHeight }, 4, devicePixelRatio || 1);
    ws.send(JSON.stringify({ ...hello, t: performance.now() }));
    chip("live-connection", "watching the tablet", "ok");
  };
  ws.onmessage = (event) => {
    const frame = readFrame(event.data);
    if (frame && frame.type === "state") live(frame);
  };
  ws.onclose = () => {
    chip("live-connection", "tablet view lost: reconnecting", "warn");
    setTimeout(watch, 1500);
  };
}

wire();
poll();
watch();
setInterval(tick, 100);
