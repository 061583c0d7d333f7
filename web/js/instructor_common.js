// What the parts of the instructor's page share: the element look-ups, the status line, the
// sections shown, the class open and its live updates, and running an action whose errors go
// to the status line.

import { api, describe } from "./api.js";

export const $ = (id) => document.getElementById(id);
const sections = { signin: $("signin"), classes: $("classes"), view: $("class-view") };
const note = $("status");
/** The page's state: the class open (`current`: {code, grid, student}) and its live updates. */
export const page = { current: null, stream: null, pollTimer: null };

export function say(message, kind = "info") {
  note.textContent = message;
  note.dataset.kind = kind;
  note.hidden = !message;
}

export function show(name) {
  for (const [key, node] of Object.entries(sections)) node.hidden = key !== name;
  $("account").hidden = name === "signin";
}

export function stopLive() {
  if (page.stream) page.stream.close();
  page.stream = null;
  clearTimeout(page.pollTimer);
  page.pollTimer = null;
}

export function el(tag, attrs = {}, text) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value == null || value === false) continue;
    if (key === "class") node.className = value;
    else node.setAttribute(key, value === true ? "" : value);
  }
  if (text != null) node.textContent = text;
  return node;
}

export const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
export const when = (iso) => (iso ? new Date(iso).toLocaleString() : "—");
export const classPath = (suffix = "") => `/api/instructor/classes/${encodeURIComponent(page.current.code)}${suffix}`;

export function failed(err) {
  if (err && (err.code === "not_signed_in" || err.status === 401)) {
    stopLive();
    show("signin");
    say("Please sign in.", "info");
    return;
  }
  say(describe(err), "error");
}

/** Run an action of the page: its errors go to the status line. */
export async function act(fn) {
  try {
    return await fn();
  } catch (err) {
    failed(err);
    return undefined;
  }
}
