// The student's class, when they joined one: this browser remembers that it joined (and the
// resume key) in localStorage "lagrangelab:class", so a student who never joins makes no class
// request at all; the session itself is the server's HttpOnly cookie, read by GET /api/me.

import { api } from "./api.js";

const KEY = "lagrangelab:class";

export function remembered() {
  try {
    const data = JSON.parse(localStorage.getItem(KEY) || "null");
    return data && typeof data === "object" ? data : null;
  } catch (_) {
    return null;
  }
}

export function remember(data) {
  try {
    if (data) localStorage.setItem(KEY, JSON.stringify(data));
    else localStorage.removeItem(KEY);
  } catch (_) {
    /* storage disabled: the class is only not remembered here */
  }
}

let current = null;

/** GET /api/me when this browser joined a class, else null (and forgets a session that ended). */
export function me({ fresh = false } = {}) {
  if (!remembered()) return Promise.resolve(null);
  if (!current || fresh) {
    current = api("/api/me").catch((err) => {
      if (err.status === 401) remember(null);
      return null;
    });
  }
  return current;
}
