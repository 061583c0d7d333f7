// The student's progress, kept in this browser only: localStorage "lagrangelab:progress" holds
// {"<lesson slug>": {"<exercise id>": {"at": "<ISO time>", "answer": "<the accepted answer>"}}}.

export const KEY = "lagrangelab:progress";

export function load() {
  try {
    const data = JSON.parse(localStorage.getItem(KEY) || "{}");
    return data && typeof data === "object" ? data : {};
  } catch (_) {
    return {};
  }
}

function save(data) {
  try {
    localStorage.setItem(KEY, JSON.stringify(data));
  } catch (_) {
    /* storage full or disabled: progress is only not remembered */
  }
}

export function solved(slug, id) {
  const lesson = load()[slug];
  return lesson && lesson[id] ? lesson[id] : null;
}

export function markSolved(slug, id, answer) {
  const data = load();
  data[slug] = data[slug] || {};
  data[slug][id] = { at: new Date().toISOString(), answer };
  save(data);
}

/** How many of `ids` are solved in lesson `slug`. */
export function countSolved(slug, ids) {
  const lesson = load()[slug] || {};
  return ids.filter((id) => lesson[id]).length;
}

export function reset(slug) {
  const data = load();
  delete data[slug];
  save(data);
}
