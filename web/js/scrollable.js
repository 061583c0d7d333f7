// Wide content a keyboard can scroll: a formula, an equation or a table wider than its box
// scrolls sideways (CSS overflow-x: auto); such a box is made focusable (tabindex="0", so the
// arrow keys scroll it) while it overflows, and is given back to the normal tab order when it
// fits again (a wider window, a collapsed entry). Boxes are looked at again whenever the page
// changes (a derivation arrives, math is typeset), a font finishes loading, or the window is resized.

/** The boxes that may scroll sideways (typeset.js watches the formulas inside them through them). */
export const SELECTOR = ".math.display, div.math, .equation, .entry-body, .solution-text, pre, .figure, .lesson-body table, .grid-scroll, .grid-wrap";

function overflows(el) {
  const style = getComputedStyle(el);
  const scrolls = (v) => v === "auto" || v === "scroll";
  return (scrolls(style.overflowX) && el.scrollWidth > el.clientWidth + 1)
    || (scrolls(style.overflowY) && el.scrollHeight > el.clientHeight + 1);
}

/** Make each scrolling box among `boxes` keyboard-focusable, and only those. Every box is
 *  measured before any is changed: one layout, not one per box. */
function mark(boxes) {
  const scrolling = boxes.map(overflows); // each box that scrolls, nested ones included (each scrolls apart)
  boxes.forEach((el, i) => {
    const scrolls = scrolling[i];
    if (scrolls && !el.hasAttribute("tabindex")) {
      el.tabIndex = 0;
      el.dataset.scrolls = "1";
    } else if (!scrolls && el.dataset.scrolls) {
      el.removeAttribute("tabindex");
      delete el.dataset.scrolls;
    }
  });
}

/** Make each scrolling box under ``root`` keyboard-focusable, and only those. */
export function markScrollables(root = document) {
  mark([...root.querySelectorAll(SELECTOR)]);
}

/** The boxes a batch of mutations may have changed: those inside what was added or shown (an
 *  attribute changed), and those around where it happened (a box's content grew or shrank). */
function touched(records, root) {
  const boxes = new Set();
  for (const record of records) {
    const inside = record.type === "childList" ? [...record.addedNodes] : [record.target];
    for (const node of inside) {
      if (node.nodeType !== Node.ELEMENT_NODE) continue;
      if (node.matches(SELECTOR)) boxes.add(node);
      for (const box of node.querySelectorAll(SELECTOR)) boxes.add(box);
    }
    let around = record.target.nodeType === Node.ELEMENT_NODE ? record.target : record.target.parentElement;
    while (around && root.contains(around) && (around = around.closest(SELECTOR))) {
      boxes.add(around);
      around = around.parentElement;
    }
  }
  return [...boxes].filter((box) => box.isConnected);
}

/** Keep :func:`markScrollables` true for the page as it changes. A change to the page looks
 *  again at the boxes it touched (a derivation's step arriving: that step's boxes, not every
 *  step before it); a resize, a font, or the page's width changing (a scrollbar) at them all. */
export function watchScrollables(root = document.body) {
  let pending = false;
  let first = true;
  let whole = true;
  let width = 0;
  const records = [];
  const later = (changes) => {
    if (Array.isArray(changes)) for (const record of changes) records.push(record); // (thousands when a step is typeset)
    else whole = true;
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      const nowWidth = document.documentElement.clientWidth;
      if (nowWidth !== width) whole = true;
      width = nowWidth;
      if (whole) markScrollables(root);
      else mark(touched(records, root));
      whole = false;
      records.length = 0;
      if (first && document.fonts) {
        // asked only now: document.fonts.ready brings the page's style up to date at once,
        // which on a page just built is a whole layout of it before its first frame
        first = false;
        document.fonts.ready.then(() => later());
      }
    });
  };
  new MutationObserver(later).observe(root, { childList: true, subtree: true, attributes: true, attributeFilter: ["hidden", "open", "class"] });
  window.addEventListener("resize", () => later());
  if (document.fonts) document.fonts.addEventListener("loadingdone", () => later()); // a web font arriving widens typeset math without changing the DOM
  later();
}
