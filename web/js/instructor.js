// The instructor's page: sign in, the classes, a class's live grid (server-sent events from
// GET /api/instructor/classes/{code}/events, polling with ?since= if the stream fails), the
// grades CSV, the most common wrong answers of an exercise, the class settings, sign out.
// Names and titles are set only as text (textContent), never as HTML.

import { api, describe, url } from "./api.js";

const $ = (id) => document.getElementById(id);
const sections = { signin: $("signin"), classes: $("classes"), view: $("class-view") };
const note = $("status");
let stream = null;
let pollTimer = null;
let current = null; // {code, grid}

function say(message, kind = "info") {
  note.textContent = message;
  note.dataset.kind = kind;
  note.hidden = !message;
}

function show(name) {
  for (const [key, node] of Object.entries(sections)) node.hidden = key !== name;
  $("account").hidden = name === "signin";
}

function stopLive() {
  if (stream) stream.close();
  stream = null;
  clearTimeout(pollTimer);
  pollTimer = null;
}

function el(tag, attrs = {}, text) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value == null || value === false) continue;
    if (key === "class") node.className = value;
    else node.setAttribute(key, value === true ? "" : value);
  }
  if (text != null) node.textContent = text;
  return node;
}

function failed(err) {
  if (err && (err.code === "not_signed_in" || err.status === 401)) {
    stopLive();
    show("signin");
    say("Please sign in.", "info");
    return;
  }
  say(describe(err), "error");
}

// ---- sign in and out ------------------------------------------------------------------------

$("signin-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const button = form.querySelector("button");
  button.disabled = true;
  say("Signing in…");
  try {
    await api("/api/instructor/login", { email: form.elements.email.value.trim(), password: form.elements.password.value });
    form.elements.password.value = "";
    say("");
    await start();
  } catch (err) {
    say(describe(err), "error");
  } finally {
    button.disabled = false;
  }
});

$("signout").addEventListener("click", async () => {
  stopLive();
  try {
    await api("/api/instructor/logout", {});
  } catch (_) {
    /* signed out anyway */
  }
  current = null;
  history.replaceState(null, "", location.pathname);
  show("signin");
  say("Signed out.");
});

// ---- classes ----------------------------------------------------------------------------------

async function listClasses() {
  const classes = await api("/api/instructor/classes");
  const list = $("class-list");
  list.replaceChildren();
  if (!classes.length) list.append(el("li", { class: "muted" }, "No class yet: create one below."));
  for (const c of classes) {
    const li = el("li", { class: "class-item", "data-code": c.code });
    const link = el("a", { href: `#class=${encodeURIComponent(c.code)}`, class: "class-open" }, c.title);
    li.append(link, el("span", { class: "class-code" }, c.code),
      el("span", { class: "muted" }, `${c.students} student${c.students === 1 ? "" : "s"}`));
    list.append(li);
  }
}

$("new-class").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const title = form.elements.title.value.trim();
  if (!title) {
    say("Give the class a title.", "error");
    return;
  }
  try {
    const created = await api("/api/instructor/classes", { title });
    form.elements.title.value = "";
    say("");
    location.hash = `class=${encodeURIComponent(created.code)}`;
  } catch (err) {
    failed(err);
  }
});

$("back").addEventListener("click", (event) => {
  event.preventDefault();
  history.pushState(null, "", location.pathname);
  route();
});

// ---- one class: the live grid ---------------------------------------------------------------

function exerciseLabel(id, index, ids) {
  const m = /^l(\d+)-/.exec(id);
  if (!m) return String(index + 1);
  const sameLesson = ids.slice(0, index).filter((other) => other.startsWith(`l${m[1]}-`)).length;
  return `${Number(m[1])}.${sameLesson + 1}`;
}

function renderGrid(grid) {
  current.grid = grid;
  const klass = grid.class;
  $("class-view-title").textContent = klass.title;
  $("join-code").textContent = klass.code;
  const settings = $("settings-form");
  if (document.activeElement == null || !settings.contains(document.activeElement)) {
    settings.elements.max_attempts.value = klass.max_attempts == null ? "" : klass.max_attempts;
    settings.elements.hint_after.value = klass.hint_after == null ? 0 : klass.hint_after;
  }
  const table = $("grid");
  const head = el("tr");
  head.append(el("th", { scope: "col", class: "student-col" }, "Student"), el("th", { scope: "col", class: "total-col" }, "Solved"));
  grid.exercises.forEach((id, i) => {
    const th = el("th", { scope: "col", class: "exercise-col" });
    const button = el("button", { type: "button", class: "exercise-button", title: id, "data-exercise": id, "aria-label": `Exercise ${id}: wrong answers` }, exerciseLabel(id, i, grid.exercises));
    button.addEventListener("click", () => openExercise(id));
    th.append(button);
    head.append(th);
  });
  table.tHead.replaceChildren(head);
  const body = el("tbody");
  for (const student of grid.students) {
    const row = el("tr", { "data-student": student.id });
    row.append(el("th", { scope: "row", class: "student-col" }, student.name));
    row.append(el("td", { class: "total-col" }, `${student.solved}/${grid.exercises.length}`));
    const cells = grid.cells[student.id] || {};
    for (const id of grid.exercises) {
      const cell = cells[id];
      const td = el("td", {
        class: `cell${cell ? (cell.solved ? " solved" : " tried") : ""}`,
        "data-exercise": id,
        "data-attempts": cell ? cell.attempts : 0,
        "data-solved": cell && cell.solved ? "1" : "0",
        title: `${student.name} · ${id}: ${cell ? `${cell.attempts} attempt${cell.attempts === 1 ? "" : "s"}${cell.solved ? ", solved" : ""}` : "not tried"}`,
      }, cell ? String(cell.attempts) : "");
      row.append(td);
    }
    body.append(row);
  }
  table.tBodies[0].replaceWith(body);
  $("grid-empty").hidden = grid.students.length > 0;
  $("live").textContent = `Live · updated ${new Date().toLocaleTimeString()}`;
}

function poll(code, cursor) {
  pollTimer = setTimeout(async () => {
    if (!current || current.code !== code) return;
    try {
      const update = await api(`/api/instructor/classes/${encodeURIComponent(code)}?since=${encodeURIComponent(cursor)}`);
      if (update.changed) renderGrid(update);
      poll(code, update.cursor);
    } catch (err) {
      failed(err);
      if (err.status !== 401 && current && current.code === code) poll(code, cursor);
    }
  }, 3000);
}

function live(code) {
  stopLive();
  if (!("EventSource" in window)) {
    poll(code, "");
    return;
  }
  stream = new EventSource(url(`/api/instructor/classes/${encodeURIComponent(code)}/events`));
  stream.addEventListener("grid", (event) => {
    if (current && current.code === code) renderGrid(JSON.parse(event.data));
  });
  stream.addEventListener("error", (event) => {
    if (event.data) { // the server's own "error" event: the session ended or the class is gone
      stopLive();
      const detail = JSON.parse(event.data).detail || {};
      failed({ status: detail.error === "not_signed_in" ? 401 : 400, code: detail.error, message: detail.message });
      return;
    }
    if (stream && stream.readyState === EventSource.CLOSED) { // refused: fall back to polling
      stopLive();
      $("live").textContent = "Live updates by polling";
      poll(code, current && current.grid ? current.grid.cursor : "");
    } else {
      $("live").textContent = "Reconnecting…";
    }
  });
}

async function openClass(code) {
  current = { code, grid: null };
  show("view");
  $("exercise-detail").hidden = true;
  $("grades-link").href = url(`/api/instructor/classes/${encodeURIComponent(code)}/grades.csv`);
  try {
    renderGrid(await api(`/api/instructor/classes/${encodeURIComponent(code)}`));
    live(code);
  } catch (err) {
    failed(err);
  }
}

async function openExercise(id) {
  const code = current.code;
  const box = $("exercise-detail");
  try {
    const detail = await api(`/api/instructor/classes/${encodeURIComponent(code)}/exercises/${encodeURIComponent(id)}`);
    box.hidden = false;
    $("exercise-title").textContent = `Exercise ${id}`;
    $("exercise-summary").textContent = `${detail.attempts} attempt${detail.attempts === 1 ? "" : "s"}, solved by ${detail.solved} student${detail.solved === 1 ? "" : "s"}.`;
    const body = el("tbody");
    if (!detail.wrong_answers.length) {
      const row = el("tr");
      row.append(el("td", { colspan: "4", class: "muted" }, "No wrong answer yet."));
      body.append(row);
    }
    for (const w of detail.wrong_answers) {
      const row = el("tr");
      const answer = el("td");
      answer.append(el("code", {}, w.answer));
      row.append(answer, el("td", { class: `kind kind-${w.kind}` }, w.kind), el("td", {}, String(w.count)), el("td", {}, String(w.students ?? "")));
      body.append(row);
    }
    box.querySelector("table tbody").replaceWith(body);
    box.scrollIntoView({ block: "nearest" });
  } catch (err) {
    failed(err);
  }
}

$("settings-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const max = form.elements.max_attempts.value.trim();
  const hint = form.elements.hint_after.value.trim();
  const body = { max_attempts: max === "" ? null : Number(max), hint_after: hint === "" ? 0 : Number(hint) };
  if ((body.max_attempts !== null && !(Number.isInteger(body.max_attempts) && body.max_attempts >= 1)) || !(Number.isInteger(body.hint_after) && body.hint_after >= 0)) {
    say("Attempts: a whole number from 1 (or empty for no limit); hints: a whole number from 0.", "error");
    return;
  }
  try {
    await api(`/api/instructor/classes/${encodeURIComponent(current.code)}`, body, { method: "PATCH" });
    say("Settings saved.");
  } catch (err) {
    failed(err);
  }
});

// ---- start --------------------------------------------------------------------------------------

function route() {
  stopLive();
  const m = /^#class=(.+)$/.exec(location.hash);
  if (m) {
    openClass(decodeURIComponent(m[1]));
  } else {
    current = null;
    show("classes");
    listClasses().catch(failed);
  }
}

async function start() {
  try {
    const me = await api("/api/instructor/me");
    $("who").textContent = me.instructor.email;
    route();
  } catch (err) {
    if (err.status === 401) {
      show("signin");
    } else {
      say(describe(err), "error");
    }
  }
}

const courseLink = $("course-url");
courseLink.textContent = new URL(courseLink.getAttribute("href"), location.href).href;
window.addEventListener("hashchange", route);
start().finally(() => {
  document.documentElement.dataset.ready = "1";
});
