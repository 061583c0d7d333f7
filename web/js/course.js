// The course page: each lesson's progress from localStorage.

import { countSolved } from "./progress.js";

for (const item of document.querySelectorAll(".lesson-item[data-slug]")) {
  const ids = JSON.parse(item.dataset.exercises || "[]");
  const out = item.querySelector(".lesson-progress");
  if (!out || !ids.length) continue;
  const done = countSolved(item.dataset.slug, ids);
  out.textContent = `${done} of ${ids.length} exercise${ids.length === 1 ? "" : "s"} solved`;
  item.dataset.state = done === 0 ? "new" : done === ids.length ? "done" : "started";
  const bar = document.createElement("span");
  bar.className = "bar";
  bar.setAttribute("aria-hidden", "true");
  bar.style.setProperty("--done", `${Math.round((100 * done) / ids.length)}%`);
  out.prepend(bar);
}
document.documentElement.dataset.ready = "1";
