// The instructor's page, the class's own part: its facts and settings, the archive, the join
// code, the co-instructors, the deadlines and the grade-file links.

import { api, url } from "./api.js";
import { $, act, classPath, el, page, plural, say } from "./instructor_common.js";

export function renderClassFacts(klass) {
  $("class-view-title").textContent = klass.title;
  $("join-code").textContent = klass.code;
  const facts = [plural(klass.students, "student"), klass.join_open ? "joining open" : "joining closed"];
  if (klass.archived) facts.push("archived");
  $("class-state").textContent = facts.join(" · ");
  $("archive").textContent = klass.archived ? "Unarchive class" : "Archive class";
  const settings = $("settings-form");
  if (document.activeElement == null || !settings.contains(document.activeElement)) {
    settings.elements.max_attempts.value = klass.max_attempts == null ? "" : klass.max_attempts;
    settings.elements.hint_after.value = klass.hint_after == null ? 0 : klass.hint_after;
    settings.elements.solution_after.value = klass.solution_after == null ? "" : klass.solution_after;
    settings.elements.student_id_rule.value = klass.student_id_rule || "";
    settings.elements.join_open.checked = klass.join_open !== false;
  }
  setGradeLinks(klass.code);
}

export function setGradeLinks(code) {
  const base = `/api/instructor/classes/${encodeURIComponent(code)}/grades.csv`;
  $("grades-link").href = url(base);
  $("grades-canvas").href = url(`${base}?format=canvas`);
  $("grades-moodle").href = url(`${base}?format=moodle`);
}

function wholeOrNull(text, low) {
  if (text === "") return null;
  const n = Number(text);
  return Number.isInteger(n) && n >= low ? n : NaN;
}

$("settings-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const body = {
    max_attempts: wholeOrNull(form.elements.max_attempts.value.trim(), 1),
    hint_after: wholeOrNull(form.elements.hint_after.value.trim(), 0) ?? 0,
    solution_after: wholeOrNull(form.elements.solution_after.value.trim(), 0),
    student_id_rule: form.elements.student_id_rule.value || null,
    join_open: form.elements.join_open.checked,
  };
  if ([body.max_attempts, body.hint_after, body.solution_after].some((v) => Number.isNaN(v))) {
    say("Attempts: a whole number from 1 (or empty for no limit); hints and solutions: a whole number from 0.", "error");
    return;
  }
  await act(async () => {
    renderClassFacts(await api(classPath(), body, { method: "PATCH" }));
    say("Settings saved.");
  });
});

$("archive").addEventListener("click", () => act(async () => {
  const archived = !(page.current.grid && page.current.grid.class.archived);
  const klass = await api(classPath(), { archived }, { method: "PATCH" });
  page.current.grid.class = { ...page.current.grid.class, ...klass };
  renderClassFacts(page.current.grid.class);
  say(archived ? "Class archived." : "Class taken out of the archive.");
}));


export async function loadInstructors() {
  const people = await api(classPath("/instructors"));
  const list = $("co-list");
  list.replaceChildren();
  for (const p of people) {
    const li = el("li", {}, `${p.email} (${p.role})`);
    if (p.role === "co-instructor") {
      const remove = el("button", { type: "button", class: "button secondary small" }, `Remove ${p.email}`);
      remove.addEventListener("click", () => act(async () => {
        await api(classPath(`/instructors/${encodeURIComponent(p.email)}`), {}, { method: "DELETE" });
        await loadInstructors();
      }));
      li.append(" ", remove);
    }
    list.append(li);
  }
}

$("co-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  await act(async () => {
    await api(classPath("/instructors"), { email: form.elements.email.value.trim() });
    form.elements.email.value = "";
    say("Co-instructor added.");
    await loadInstructors();
  });
});

let lessonTitles = null;

async function loadLessons() {
  if (!lessonTitles) lessonTitles = await api("/api/lessons");
  const select = $("assignment-form").elements.slug;
  if (!select.options.length) {
    for (const lesson of lessonTitles) select.append(el("option", { value: lesson.slug }, lesson.title));
  }
  const zone = $("assignment-form").elements.time_zone;
  if (!zone.value) zone.value = Intl.DateTimeFormat().resolvedOptions().timeZone || "UTC";
  const zones = $("zones");
  if (!zones.options.length && Intl.supportedValuesOf) {
    for (const z of Intl.supportedValuesOf("timeZone")) zones.append(el("option", { value: z }));
  }
}

export async function loadAssignments() {
  await loadLessons();
  const rows = await api(classPath("/assignments"));
  const body = el("tbody");
  if (!rows.length) {
    const row = el("tr");
    row.append(el("td", { colspan: "4", class: "muted" }, "No deadline yet."));
    body.append(row);
  }
  for (const a of rows) {
    const row = el("tr");
    const cell = el("td");
    const remove = el("button", { type: "button", class: "button secondary small" }, `Remove deadline of ${a.title}`);
    remove.addEventListener("click", () => act(async () => {
      await api(classPath(`/assignments/${encodeURIComponent(a.slug)}`), {}, { method: "DELETE" });
      await loadAssignments();
    }));
    cell.append(remove);
    row.append(el("td", {}, a.title), el("td", {}, a.due.replace("T", " ")), el("td", {}, a.time_zone), cell);
    body.append(row);
  }
  $("assignment-table").tBodies[0].replaceWith(body);
}

$("assignment-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = event.currentTarget;
  const slug = form.elements.slug.value;
  await act(async () => {
    await api(classPath(`/assignments/${encodeURIComponent(slug)}`),
      { due: form.elements.due.value, time_zone: form.elements.time_zone.value.trim() }, { method: "PUT" });
    say("Deadline set.");
    await loadAssignments();
  });
});

/** Wire the button that makes a new join code: the class is opened again under it. */
export function initSettings(openClass) {
  $("rotate-code").addEventListener("click", () => act(async () => {
    if (!window.confirm("Make a new join code? The old one stops working at once.")) return;
    const { code } = await api(classPath("/code"), {});
    page.current.code = code;
    history.replaceState(null, "", `#class=${encodeURIComponent(code)}`);
    say(`New join code: ${code}.`);
    await openClass(code);
  }));
}
