// The operator's side of a user study (docs/study.md "Server"): while a study has a current
// participant, the tablet shows the current task in words with its timer (a banner that lets
// every touch through), and after a condition the questionnaire that is due: raw NASA-TLX
// (six scales, 0..100 in steps of 5, one tap each; where the plan asks for the weighted TLX,
// its 15 pairs, one tap each) and the plan's questions. A trial that
// starts switches the tablet to its condition's screen and settings.

import { send } from "./messages.js";
import { onPress } from "./press.js";

const token = new URLSearchParams(location.search).get("token") || "";
const POLL_MS = 500;
let view = {};
let viewAt = 0;
let banner = null;
let sheet = null;
let sheetFor = null;

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === "testid") node.dataset.testid = value;
    else node.setAttribute(key, value);
  }
  node.append(...children);
  return node;
}

async function post(action, body) {
  const response = await fetch(`study/api/${action}?token=${encodeURIComponent(token)}`, {
    method: "POST", body: JSON.stringify(body), headers: { "Content-Type": "application/json" },
  });
  const data = await response.json();
  return response.ok ? null : data.error || `refused (${response.status})`;
}

function showBanner(task) {
  if (!task) { banner?.remove(); banner = null; return; }
  if (!banner) {
    banner = el("div", { id: "study-task", testid: "study-task", role: "status" });
    document.body.append(banner);
  }
  const words = el("span", { testid: "study-task-text" }, task.text);
  const timer = el("span", { class: "study-timer", testid: "study-timer" });
  const screen = el("span", { class: "study-screen" },
    `${task.running ? "" : "Next task. "}Screen: ${task.screen} · repetition ${task.repetition} ` +
    `of ${task.repetitions}`);
  banner.dataset.running = String(task.running);
  banner.replaceChildren(words, timer, screen);
  tick();
}

function tick() {
  const task = view.task;
  const timer = banner?.querySelector(".study-timer");
  if (!timer || !task) return;
  const seconds = task.running && task.elapsed_s != null
    ? task.elapsed_s + (performance.now() - viewAt) / 1000 : 0;
  timer.textContent = `${seconds.toFixed(1)} s`;
}

function scaleRow(key, question, low, high, values, labels, chosen) {
  const cells = el("div", { class: "cells", role: "radiogroup", "aria-label": question });
  for (const value of values) {
    const b = el("button", { testid: `${key}-${value}`, "aria-pressed": "false" },
      labels ? String(value) : "");
    b.title = String(value);
    onPress(b, () => {
      chosen.set(key, value);
      for (const other of cells.children) other.setAttribute("aria-pressed", String(other === b));
      sheet.querySelector("[data-testid=questionnaire-submit]").disabled = !complete();
    });
    cells.append(b);
  }
  return el("div", { class: "scale" }, el("div", { class: "q" }, question), cells,
    el("div", { class: "ends" }, el("span", {}, low), el("span", {}, high)));
  function complete() { return sheet.required.every((k) => chosen.has(k)); }
}

function pairRow(key, titles, chosen) {
  const cells = el("div", { class: "cells pair", role: "radiogroup" });
  titles.forEach((title, value) => {
    const b = el("button", { testid: `pair-${key.slice(2)}-${value}`, "aria-pressed": "false" },
      title);
    onPress(b, () => {
      chosen.set(key, value);
      for (const other of cells.children) other.setAttribute("aria-pressed", String(other === b));
      sheet.querySelector("[data-testid=questionnaire-submit]").disabled =
        !sheet.required.every((k) => chosen.has(k));
    });
    cells.append(b);
  });
  return el("div", { class: "scale" }, cells);
}

function showQuestionnaire(due) {
  if (!due) { sheet?.remove(); sheet = null; sheetFor = null; return; }
  const key = JSON.stringify(due);
  if (sheet && (sheetFor === key || sheet.busy)) return; // never rebuilt under a submit
  sheet?.remove();
  sheetFor = key;
  const chosen = new Map();
  const tlxValues = Array.from({ length: 21 }, (_, i) => i * 5);
  sheet = el("div", { id: "questionnaire", testid: "questionnaire", role: "dialog" },
    el("h2", {}, "A few questions about the control you just used"));
  sheet.required = [];
  for (const s of due.tlx) {
    sheet.required.push(`tlx-${s.key}`);
    sheet.append(scaleRow(`tlx-${s.key}`, `${s.title}: ${s.question}`, s.low, s.high,
      tlxValues, false, chosen));
  }
  if (due.pairs && due.pairs.length) {
    sheet.append(el("h3", {}, "For each pair: which contributed more to your workload?"));
  }
  for (const [a, aTitle, b, bTitle] of due.pairs || []) {
    const key = `p-${a}-${b}`;
    sheet.required.push(key);
    sheet.append(pairRow(key, [aTitle, bTitle], chosen));
  }
  for (const q of due.questions) {
    sheet.required.push(`q-${q.id}`);
    const values = Array.from({ length: q.high - q.low + 1 }, (_, i) => q.low + i);
    sheet.append(scaleRow(`q-${q.id}`, q.text, q.low_label, q.high_label, values, true, chosen));
  }
  const message = el("p", { testid: "questionnaire-message", role: "alert" });
  const submit = el("button", { class: "submit", testid: "questionnaire-submit" }, "Done");
  submit.disabled = true;
  onPress(submit, async () => {
    submit.disabled = true;
    const mine = sheet;
    mine.busy = true;
    const pick = (prefix) => Object.fromEntries([...chosen].filter(([k]) => k.startsWith(prefix))
      .map(([k, v]) => [k.slice(prefix.length), v]));
    const parts = [["tlx", due.tlx, "tlx-"], ["tlx_pairs", due.pairs || [], "p-"],
      ["questions", due.questions, "q-"]];
    let error = null;
    try {
      for (const [questionnaire, items, prefix] of parts) {
        if (!error && items.length) {
          error = await post("answer", { questionnaire, values: pick(prefix) });
        }
      }
    } catch {
      error = "The server cannot be reached: tap Done again.";
    } finally {
      mine.busy = false;
    }
    message.textContent = error ? error : "Thank you.";
    submit.disabled = false;
  });
  sheet.append(message, submit);
  document.body.append(sheet);
}

// A trial that starts puts the tablet on its condition's screen with its synergy and speed
// scale, through the page itself (window.mtrc), so the session's log records them as the
// operator's own tab press and messages.
let appliedTrial = null;

function applyCondition(task) {
  const page = window.mtrc;
  if (!task || !task.running || appliedTrial === task.trial || !page || page.role !== "controller") {
    return;
  }
  appliedTrial = task.trial;
  if (page.mode !== task.mode) page.showScreen(task.mode);
  const settings = task.settings || {};
  if (settings.synergy) page.send(send.synergy(settings.synergy));
  if (settings.speed_scale) page.send(send.speedScale(settings.speed_scale));
}

async function poll() {
  try {
    const response = await fetch(`study/api/tablet?token=${encodeURIComponent(token)}`,
      { cache: "no-store" });
    if (response.ok) {
      view = await response.json();
      viewAt = performance.now();
      showQuestionnaire(view.questionnaire || null);
      showBanner(view.questionnaire ? null : view.task || null);
      applyCondition(view.questionnaire ? null : view.task || null);
    }
  } catch { /* the page's own status line reports a lost server */ }
  setTimeout(poll, POLL_MS);
}

const link = el("link", { rel: "stylesheet", href: "static/study.css" });
document.head.append(link);
poll();
setInterval(tick, 100);
