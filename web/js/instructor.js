// The instructor's page: sign in, the classes, a class's live grid (server-sent events from
// GET /api/instructor/classes/{code}/events, polling with ?since= if the stream fails) grouped
// by lesson with exercises and concept checks apart, a student's history and the actions on a
// student (rename, number, remove, new resume key, merge), the wrong answers of an item with who
// gave them, the class's settings, join code, archive, co-instructors and deadlines, and the
// grade files (plain, Canvas, Moodle). Names and titles are set only as text, never as HTML.


import { api, describe, url } from "./api.js";
import { $, act, classPath, el, failed, page, plural, say, show, stopLive, when } from "./instructor_common.js";
import { initSettings, loadAssignments, loadInstructors, renderClassFacts, setGradeLinks } from "./instructor_settings.js";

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
  page.current = null;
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
    const li = el("li", { class: `class-item${c.archived ? " archived" : ""}`, "data-code": c.code });
    const link = el("a", { href: `#class=${encodeURIComponent(c.code)}`, class: "class-open" }, c.title);
    li.append(link, el("span", { class: "class-code" }, c.code), el("span", { class: "muted" }, plural(c.students, "student")));
    if (c.role === "co-instructor") li.append(el("span", { class: "badge" }, "co-instructor"));
    if (c.archived) li.append(el("span", { class: "badge" }, "archived"));
    if (!c.join_open) li.append(el("span", { class: "badge" }, "joining closed"));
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
  await act(async () => {
    const created = await api("/api/instructor/classes", { title });
    form.elements.title.value = "";
    say("");
    location.hash = `class=${encodeURIComponent(created.code)}`;
  });
});

$("back").addEventListener("click", (event) => {
  event.preventDefault();
  history.pushState(null, "", location.pathname);
  route();
});

// ---- one class: the live grid ---------------------------------------------------------------

/** The grid's columns: per lesson its exercises, then its concept checks, with their labels. */
function columns(grid) {
  const known = new Set(grid.exercises);
  return (grid.lessons || []).map((lesson) => ({
    lesson,
    groups: [
      { kind: "exercise", title: "Exercises", ids: lesson.exercises.filter((id) => known.has(id)), prefix: "E" },
      { kind: "concept", title: "Checks", ids: lesson.concepts.filter((id) => known.has(id)), prefix: "C" },
    ].filter((g) => g.ids.length),
  }));
}

function headerRows(grid, cols) {
  const lessons = el("tr");
  const kinds = el("tr");
  const items = el("tr");
  for (const [text, cls] of [["Student", "student-col"], ["Solved", "total-col"], ["Checks", "total-col"], ["Last seen", "seen-col"]]) {
    lessons.append(el("th", { scope: "col", rowspan: "3", class: cls }, text));
  }
  for (const { lesson, groups } of cols) {
    const span = groups.reduce((n, g) => n + g.ids.length, 0);
    lessons.append(el("th", { scope: "colgroup", colspan: String(span), class: "lesson-col" }, lesson.title));
    for (const group of groups) {
      kinds.append(el("th", { scope: "colgroup", colspan: String(group.ids.length), class: `kind-col ${group.kind}` }, group.title));
      group.ids.forEach((id, i) => {
        const th = el("th", { scope: "col", class: `exercise-col ${group.kind}` });
        const button = el("button", { type: "button", class: "exercise-button", title: id, "data-exercise": id }, `${group.prefix}${i + 1}`);
        button.addEventListener("click", () => openExercise(id, `${lesson.title}, ${group.prefix}${i + 1}`));
        th.append(button);
        items.append(th);
      });
    }
  }
  return [lessons, kinds, items];
}

function cellNode(student, id, kind, cell) {
  let state = "";
  if (cell) state = cell.score ? " solved" : kind === "concept" && cell.solved ? " later" : " tried";
  const marks = cell ? [cell.late ? "late" : "", cell.revealed ? "rev" : ""].filter(Boolean) : [];
  const text = cell ? [String(cell.attempts), ...marks].join(" ") : "";
  const summary = cell
    ? `${plural(cell.attempts, "attempt")}${cell.solved ? ", solved" : ""}${kind === "concept" ? `, first attempt ${cell.score ? "right" : "wrong"}` : ""}${marks.length ? `, ${marks.join(", ")}` : ""}`
    : "not tried";
  return el("td", {
    class: `cell${state}${cell && cell.late ? " late" : ""}`,
    "data-exercise": id,
    "data-attempts": cell ? cell.attempts : 0,
    "data-solved": cell && cell.solved ? "1" : "0",
    "data-score": cell ? cell.score : 0,
    title: `${student.name} · ${id}: ${summary}`,
  }, text);
}

function studentRow(student, grid, cols) {
  const row = el("tr", { "data-student": student.id, class: student.removed ? "removed" : null });
  const th = el("th", { scope: "row", class: "student-col" });
  const open = el("button", { type: "button", class: "student-button", "data-student": student.id }, student.name);
  open.addEventListener("click", () => openStudent(student.id));
  th.append(open);
  row.append(th);
  const exercises = cols.reduce((n, c) => n + c.groups.filter((g) => g.kind === "exercise").reduce((m, g) => m + g.ids.length, 0), 0);
  const concepts = cols.reduce((n, c) => n + c.groups.filter((g) => g.kind === "concept").reduce((m, g) => m + g.ids.length, 0), 0);
  row.append(el("td", { class: "total-col" }, `${student.exercises_solved}/${exercises}`),
    el("td", { class: "total-col" }, `${student.concepts_correct}/${concepts}`),
    el("td", { class: "seen-col" }, student.removed ? "removed" : when(student.last_seen)));
  const cells = grid.cells[student.id] || {};
  for (const { groups } of cols) {
    for (const group of groups) for (const id of group.ids) row.append(cellNode(student, id, group.kind, cells[id]));
  }
  return row;
}

function renderGrid(grid) {
  page.current.grid = grid;
  if (page.current.code !== grid.class.code) page.current.code = grid.class.code;
  renderClassFacts(grid.class);
  const cols = columns(grid);
  const table = $("grid");
  table.tHead.replaceChildren(...headerRows(grid, cols));
  const body = el("tbody");
  for (const student of grid.students) body.append(studentRow(student, grid, cols));
  table.tBodies[0].replaceWith(body);
  $("grid-empty").hidden = grid.students.length > 0;
  fillMergeChoices();
  $("live").textContent = `Live · updated ${new Date().toLocaleTimeString()}`;
}

async function refresh(update) {
  if (!$("show-removed").checked) {
    renderGrid(update);
    return;
  }
  renderGrid(await api(classPath("?removed=1")));
}

function poll(code, cursor) {
  page.pollTimer = setTimeout(async () => {
    if (!page.current || page.current.code !== code) return;
    try {
      const update = await api(`/api/instructor/classes/${encodeURIComponent(code)}?since=${encodeURIComponent(cursor)}`);
      if (update.changed) await refresh(update);
      poll(code, update.cursor);
    } catch (err) {
      failed(err);
      if (err.status !== 401 && page.current && page.current.code === code) poll(code, cursor);
    }
  }, 3000);
}

function live(code) {
  stopLive();
  if (!("EventSource" in window)) {
    poll(code, "");
    return;
  }
  page.stream = new EventSource(url(`/api/instructor/classes/${encodeURIComponent(code)}/events`));
  page.stream.addEventListener("grid", (event) => {
    if (page.current && page.current.code === code) refresh(JSON.parse(event.data)).catch(failed);
  });
  page.stream.addEventListener("error", (event) => {
    if (event.data) { // the server's own "error" event: the session ended or the class is gone
      stopLive();
      const detail = JSON.parse(event.data).detail || {};
      failed({ status: detail.error === "not_signed_in" ? 401 : 400, code: detail.error, message: detail.message });
      return;
    }
    if (page.stream && page.stream.readyState === EventSource.CLOSED) { // refused: fall back to polling
      stopLive();
      $("live").textContent = "Live updates by polling";
      poll(code, page.current && page.current.grid ? page.current.grid.cursor : "");
    } else {
      $("live").textContent = "Reconnecting…";
    }
  });
}

async function openClass(code) {
  page.current = { code, grid: null, student: null };
  show("view");
  $("exercise-detail").hidden = true;
  $("student-detail").hidden = true;
  setGradeLinks(code);
  await act(async () => {
    await refresh(await api(`/api/instructor/classes/${encodeURIComponent(code)}`));
    live(code);
    await Promise.all([loadInstructors(), loadAssignments()]);
  });
}

$("show-removed").addEventListener("change", () => act(() => refresh(page.current.grid)));

// ---- an item's wrong answers ------------------------------------------------------------------

async function openExercise(id, label) {
  const box = $("exercise-detail");
  await act(async () => {
    const detail = await api(classPath(`/exercises/${encodeURIComponent(id)}`));
    box.hidden = false;
    $("exercise-title").textContent = `${detail.kind === "concept" ? "Concept check" : "Exercise"} ${label || id} (${id})`;
    $("exercise-summary").textContent = `${plural(detail.attempts, "attempt")}, solved by ${plural(detail.solved, "student")}.`;
    const body = el("tbody");
    if (!detail.wrong_answers.length) {
      const row = el("tr");
      row.append(el("td", { colspan: "6", class: "muted" }, "No wrong answer yet."));
      body.append(row);
    }
    for (const w of detail.wrong_answers) {
      const row = el("tr");
      const answer = el("td");
      answer.append(el("code", {}, w.answer));
      const byKind = Object.entries(w.by_kind || {}).map(([k, n]) => `${k} ${n}`).join(", ");
      const variants = new Map((w.variants || []).map((v) => [v.id, v.variant]));
      const who = (w.who || []).map((p) => (variants.has(p.id) ? `${p.name} (${JSON.stringify(variants.get(p.id))})` : p.name)).join(", ");
      row.append(answer, el("td", { class: `kind kind-${w.kind}` }, w.kind), el("td", {}, String(w.count)),
        el("td", {}, String(w.students ?? "")), el("td", { class: "by-kind" }, byKind), el("td", { class: "who" }, who));
      body.append(row);
    }
    box.querySelector("table tbody").replaceWith(body);
    box.scrollIntoView({ block: "nearest" });
  });
}

// ---- one student ----------------------------------------------------------------------------

function fillMergeChoices() {
  const select = $("merge-form").elements.into;
  const chosen = select.value;
  select.replaceChildren(el("option", { value: "" }, "choose the original"));
  if (!page.current || !page.current.grid) return;
  for (const s of page.current.grid.students) {
    if (s.id !== page.current.student && !s.removed) select.append(el("option", { value: s.id }, s.name));
  }
  select.value = chosen;
}

async function openStudent(id) {
  await act(async () => {
    const detail = await api(classPath(`/students/${encodeURIComponent(id)}`));
    page.current.student = id;
    const st = detail.student;
    $("student-detail").hidden = false;
    $("student-title").textContent = `${st.name}${st.removed ? " (removed)" : ""}`;
    const facts = $("student-facts");
    facts.replaceChildren();
    const rows = [["Student number", st.student_number || "—"], ["Joined", when(st.joined)], ["Last seen", when(st.last_seen)],
      ["Id", st.id]];
    if (st.merged_into) rows.push(["Merged into", st.merged_into]);
    if (st.merged_from && st.merged_from.length) rows.push(["Duplicates merged in", st.merged_from.join(", ")]);
    for (const [k, v] of rows) facts.append(el("dt", {}, k), el("dd", {}, v));
    const form = $("rename-form");
    form.elements.name.value = st.name;
    form.elements.student_number.value = st.student_number || "";
    $("new-key").hidden = true;
    for (const node of [$("reset-key"), $("remove-student"), ...$("merge-form").elements, ...form.elements]) node.disabled = st.removed;
    fillMergeChoices();
    const body = el("tbody");
    if (!detail.attempts.length) {
      const row = el("tr");
      row.append(el("td", { colspan: "9", class: "muted" }, "No attempt yet."));
      body.append(row);
    }
    for (const a of detail.attempts) {
      const row = el("tr", { class: a.correct ? "right" : "wrong" });
      const answer = el("td");
      answer.append(el("code", {}, a.answer));
      row.append(el("td", {}, when(a.time)), el("td", {}, a.exercise), el("td", {}, a.kind), answer,
        el("td", {}, a.read_as || ""), el("td", { class: `result kind-${a.result}` }, a.result),
        el("td", {}, a.variant ? JSON.stringify(a.variant) : ""), el("td", {}, a.late ? "late" : ""), el("td", {}, a.source));
      body.append(row);
    }
    $("attempt-table").tBodies[0].replaceWith(body);
    $("reveal-list").textContent = detail.reveals.length
      ? `Opened the derivation before attempting: ${detail.reveals.map((r) => r.exercise).join(", ")}.`
      : "Opened no gated derivation before attempting.";
    $("student-detail").scrollIntoView({ block: "nearest" });
  });
}

const studentPath = (suffix = "") => classPath(`/students/${encodeURIComponent(page.current.student)}${suffix}`);

$("rename-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const number = form.elements.student_number.value.trim();
  await act(async () => {
    await api(studentPath(), { name: form.elements.name.value, student_number: number || null }, { method: "PATCH" });
    say("Student saved.");
    await openStudent(page.current.student);
  });
});

$("reset-key").addEventListener("click", () => act(async () => {
  const answer = await api(studentPath("/resume-key"), {});
  $("new-key-value").textContent = answer.resume_key;
  $("new-key").hidden = false;
  say("A new resume key was made; the old one no longer works.");
}));

$("remove-student").addEventListener("click", () => act(async () => {
  if (!window.confirm("Remove this student from the class? Their attempts are kept.")) return;
  await api(studentPath(), {}, { method: "DELETE" });
  say("Student removed.");
  await openStudent(page.current.student);
}));

$("merge-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const into = event.currentTarget.elements.into.value;
  if (!into) {
    say("Choose the student to merge into.", "error");
    return;
  }
  await act(async () => {
    await api(studentPath("/merge"), { into });
    say("Merged: the attempts moved to the original.");
    await openStudent(into);
  });
});

// ---- start --------------------------------------------------------------------------------------

function route() {
  stopLive();
  const m = /^#class=(.+)$/.exec(location.hash);
  if (m) {
    openClass(decodeURIComponent(m[1]));
  } else {
    page.current = null;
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
initSettings(openClass);
window.addEventListener("hashchange", route);
start().finally(() => {
  document.documentElement.dataset.ready = "1";
});
