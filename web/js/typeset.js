// What a lesson page works on first: the math and the live parts on or near the screen.
//
// A formula is typeset (KaTeX, math.js) when it comes within AHEAD screens of the viewport;
// until then it is its TeX as text, so find-in-page still finds it. A plot's simulation or a
// 3D scene starts the same way (`whenNear`). Everything is typeset before printing and when a
// link's #hash lands on the page, so a printout and a jump to a step show it all; what is on
// the screen is typeset before the frame that would first draw it, so it never shows raw TeX.
//
// Only what is within NOW screens is typeset at once (before the next frame). The formulas
// farther off, up to AHEAD, are typeset a slice of SLICE_MS at a time while the page is idle: a
// screenful of KaTeX in one task (80-140 ms in the workbench) held up what arrived meanwhile, a
// derivation's next steps. One that scrolling brings within NOW before its turn is typeset then.

import { PENDING_MATH, typesetElement } from "./math.js";
import { SELECTOR as SCROLL_BOXES } from "./scrollable.js";

/** How far beyond the viewport, in screen heights, math is typeset and plots start. */
const AHEAD = 1;
/** How far beyond the viewport, in screen heights, math is typeset before the next frame. */
const NOW = 0.5;
/** The longest an idle slice of typesetting runs, in ms (it stops after the formula that passes it). */
const SLICE_MS = 8;

let mathWatcher = null;
let everything = false; // after printing or a #hash jump: typeset all that arrives, at once
const nearWatcher = { observer: null, callbacks: new Map() };

/** Whether a box at `rect` is within `screens` screen heights of the viewport. */
function within(rect, screens) {
  const margin = window.innerHeight * screens;
  return rect.bottom >= -margin && rect.top <= window.innerHeight + margin;
}

/** Not laid out (hidden, a closed <details>): it cannot be watched, so it is typeset now. */
function unplaced(rect) {
  return !rect.width && !rect.height;
}

/** Watch a formula through the box that may scroll it sideways (a wide table, a matrix's grid):
 *  a formula scrolled out of its box's side never meets the screen, but its box does. */
function watchMath(el) {
  if (!mathWatcher) {
    mathWatcher = new IntersectionObserver((entries) => {
      for (const entry of entries) {
        if (!entry.isIntersecting) continue;
        mathWatcher.unobserve(entry.target);
        if (within(entry.boundingClientRect, NOW)) typesetUnder(entry.target); // (a jump: it is close already)
        else typesetIdle(entry.target);
      }
    }, { rootMargin: `${AHEAD * 100}% 0px` });
  }
  mathWatcher.observe(watched(el));
}

/** What a formula is watched through: the box that may scroll it sideways (a wide table, a
 *  matrix's grid), whose other formulas are typeset with it, or itself. */
function watched(el) {
  return el.closest(SCROLL_BOXES) || el;
}

const idle = { queue: new Set(), watcher: null, asked: false };

/** Typeset the formulas under `target` in a slice of idle time, or at once if scrolling brings
 *  it within NOW screens of the viewport first. */
function typesetIdle(target) {
  if (idle.queue.has(target)) return;
  if (!idle.watcher) {
    idle.watcher = new IntersectionObserver((entries) => {
      for (const entry of entries) if (entry.isIntersecting) typesetUnder(entry.target);
    }, { rootMargin: `${NOW * 100}% 0px` });
  }
  idle.queue.add(target);
  idle.watcher.observe(target);
  askForIdleTime();
}

function askForIdleTime() {
  if (idle.asked || !idle.queue.size) return;
  idle.asked = true;
  const slice = () => {
    idle.asked = false;
    const end = performance.now() + SLICE_MS;
    for (const target of idle.queue) {
      typesetUnder(target);
      if (performance.now() >= end) break;
    }
    askForIdleTime();
  };
  if ("requestIdleCallback" in window) requestIdleCallback(slice, { timeout: 200 });
  else setTimeout(slice, 0);
}

/** Typeset the formulas under `target` now (it leaves the idle queue, if it was in it). */
function typesetUnder(target) {
  if (idle.queue.delete(target)) idle.watcher.unobserve(target);
  if (target.isConnected) pendingUnder(target).forEach(typesetElement);
}

function pendingUnder(root) {
  const found = [...root.querySelectorAll(PENDING_MATH)];
  if (root.matches && root.matches(PENDING_MATH)) found.unshift(root);
  return found;
}

/** Typeset the formulas under `root` that are on or near the screen now; watch the others. All
 *  positions are read before anything is typeset (one layout, not one per formula). */
export function typeset(root) {
  typesetPending(pendingUnder(root));
}

/** Typeset the formulas within NOW screens, those up to AHEAD in idle time, and watch the
 *  others (all of them at once after printing or a #hash jump, or where IntersectionObserver is
 *  missing: nothing to watch with). */
function typesetPending(pending) {
  if (!pending.length) return;
  if (everything || !("IntersectionObserver" in window)) {
    pending.forEach(typesetElement);
    return;
  }
  const rects = pending.map((el) => el.getBoundingClientRect());
  pending.forEach((el, i) => {
    const rect = rects[i];
    if (unplaced(rect) || within(rect, NOW)) typesetElement(el);
    else if (within(rect, AHEAD)) typesetIdle(watched(el));
    else watchMath(el);
  });
}

const soon = new Set();

/** typeset(root) before the next frame is drawn, together with every other root asked for
 *  until then (derivations arriving one after another: one layout for all, not one each). */
export function typesetSoon(root) {
  if (!soon.size) {
    requestAnimationFrame(() => {
      const roots = [...soon].filter((r) => r.isConnected);
      soon.clear();
      typesetPending(roots.flatMap(pendingUnder));
    });
  }
  soon.add(root);
}

/** Typeset every formula of the page (before printing, and before jumping to a #hash). */
export function typesetAll() {
  everything = true;
  if (mathWatcher) mathWatcher.disconnect();
  if (idle.watcher) idle.watcher.disconnect();
  idle.queue.clear();
  for (const el of document.querySelectorAll(PENDING_MATH)) typesetElement(el);
}

/** Run `start` once, when `node` comes within AHEAD screens of the viewport (at once if it is). */
export function whenNear(node, start) {
  if (!("IntersectionObserver" in window)) {
    start();
    return;
  }
  if (!nearWatcher.observer) {
    nearWatcher.observer = new IntersectionObserver((entries) => {
      for (const entry of entries) {
        if (!entry.isIntersecting) continue;
        startNow(entry.target);
      }
    }, { rootMargin: `${AHEAD * 100}% 0px` });
  }
  nearWatcher.callbacks.set(node, start);
  nearWatcher.observer.observe(node);
}

function startNow(node) {
  const start = nearWatcher.callbacks.get(node);
  nearWatcher.observer.unobserve(node);
  nearWatcher.callbacks.delete(node);
  if (start) start();
}

/** Start every plot and scene still waiting (before printing). */
export function startAll() {
  for (const node of [...nearWatcher.callbacks.keys()]) startNow(node);
}

/** The element a #hash names, if it is on this page. */
function hashTarget() {
  const id = decodeURIComponent(window.location.hash.slice(1));
  return id ? document.getElementById(id) : null;
}

/** Typeset everything, then scroll to the #hash's target again: it stays where it was put. */
function jumpToHash() {
  const target = hashTarget();
  if (!target) return;
  typesetAll();
  target.scrollIntoView();
}

/** Printing and #hash links: typeset everything first (call once, after the page is built). */
export function typesetForPrintAndLinks() {
  window.addEventListener("beforeprint", () => {
    typesetAll();
    startAll();
  });
  window.addEventListener("hashchange", jumpToHash);
  jumpToHash();
}
