// Big expressions shown so that a person can read them (a spatial arm's M has entries of
// thousands of characters): a one-line summary (size, structure, symbols) until opened, the
// full LaTeX rendered only when opened, and the exact sympy text one click away. A big matrix
// is a grid: its small entries shown, its long ones collapsed cells that open below the grid.
// Nothing is dropped: every entry opens, and "Copy" gives the exact expression.
//
// The fields read are the derivation's (docs/contract.md): `big`, `size`, `summary`, `rounded`,
// `shape`, `entries`. In an outline (`"detail": "outline"`) a large expression, entry or matrix
// has no `latex`/`sympy` but `deferred`, its path: opening it ("show") fetches it with
// `part(path)` (POST /api/derive/part), once.

import { texHTML } from "./math.js";

const ROUNDED_DIGITS = 6; // serialize.ROUNDED_DIGITS (the derivation's `display.rounded_digits`)

let uid = 0;

function el(tag, cls, text) {
  const node = document.createElement(tag);
  if (cls) node.className = cls;
  if (text !== undefined) node.textContent = text;
  return node;
}

/** "12 345" characters as "12.3k". */
export function chars(n) {
  return n < 1000 ? String(n) : `${(n / 1000).toFixed(n < 10000 ? 1 : 0)}k`;
}

/** "1 term", "208 terms". */
function termsText(n) {
  return n === 1 ? "1 term" : `${n} terms`;
}

/** How long an expression is: "12.7k characters" of LaTeX (`unit`: the word for them), or its
 * nodes ("3.4k nodes") when it is not printed yet. */
function lengthText(size, unit = "characters") {
  return size.latex_chars === undefined ? `${chars(size.nodes)} nodes` : `${chars(size.latex_chars)} ${unit}`;
}

/** The size of one expression in words: "208 terms · 12.7k characters" (not printed yet: its nodes). */
export function sizeText(size) {
  if (!size) return "";
  return `${termsText(size.terms)} · ${lengthText(size)}`;
}

/** A "show" mark on a collapsed cell or summary whose expression is fetched when opened. */
function showMark() {
  return el("span", "show-deferred", "show");
}

/** `eq` itself, or (deferred) the full form fetched by `part` (memoised by the caller). */
async function printed(eq, part) {
  if (!eq.deferred) return eq;
  if (!part) throw new Error("This expression was not sent; derive again to read it.");
  return part(eq.deferred);
}

async function copyText(text) {
  try {
    await navigator.clipboard.writeText(text);
    return true;
  } catch (_) {
    // no clipboard permission (an http page, an old browser): copy through a selected textarea
    const area = el("textarea", "copy-buffer");
    area.value = text;
    area.setAttribute("readonly", "");
    document.body.append(area);
    area.select();
    let ok = false;
    try {
      ok = document.execCommand("copy");
    } catch (_) {
      ok = false;
    }
    area.remove();
    return ok;
  }
}

/** A button that copies `text` (the exact sympy form) and says whether it did. */
export function copyButton(text, label = "Copy exact sympy") {
  const button = el("button", "secondary small copy-sympy", label);
  button.type = "button";
  button.dataset.sympy = text;
  button.title = `The exact expression in sympy syntax (${chars(text.length)} characters)`;
  button.addEventListener("click", async () => {
    const ok = await copyText(text);
    button.textContent = ok ? "Copied" : "Select and copy below";
    button.dataset.copied = String(ok);
    if (!ok) {
      const pre = el("pre", "sympy-text", text);
      button.after(pre);
    }
    setTimeout(() => (button.textContent = label), 2000);
  });
  return button;
}

function roundedNote() {
  return el("span", "rounded-note", `Decimals rounded to ${ROUNDED_DIGITS} significant digits; the sympy text is exact.`);
}

/** Render TeX into `node` once (the first time it is shown), as inline math so that KaTeX may
 * break a long sum after its + and − signs instead of drawing one line of thousands of pixels. */
function renderOnce(node, tex) {
  if (node.dataset.rendered) return;
  node.innerHTML = texHTML(tex, false);
  node.dataset.rendered = "1";
}

// LaTeX drawn at once when an entry is opened; past it, its leading terms and "draw all". KaTeX and
// the layout of one formula take the page's thread about 0.2 ms per character on a loaded machine:
// the Panda's M₁₁ (a 300k-character sum) froze the page for about a minute before it appeared.
export const DRAW_AT_ONCE = 20000;

/** The top-level terms of a LaTeX sum: `tex` cut at each " + " and " - " outside braces and
 * \left…\right pairs (a sympy sum's signs; those inside a fraction or a bracket are not cuts). */
export function topLevelTerms(tex) {
  const cuts = [];
  let depth = 0;
  for (let k = 0; k < tex.length; k++) {
    const c = tex[k];
    if (c === "{") depth++;
    else if (c === "}") depth--;
    else if (c === "\\") {
      if (tex.startsWith("\\left", k) && !/[a-zA-Z]/.test(tex[k + 5] || "")) depth++;
      else if (tex.startsWith("\\right", k) && !/[a-zA-Z]/.test(tex[k + 6] || "")) depth--;
      k++; // an escaped brace "\{" is not a group
    } else if (depth === 0 && (c === "+" || c === "-") && tex[k - 1] === " " && tex[k + 1] === " ") cuts.push(k - 1);
  }
  const terms = [];
  let start = 0;
  for (const cut of cuts) {
    terms.push(tex.slice(start, cut));
    start = cut;
  }
  terms.push(tex.slice(start));
  return terms;
}

/** Draw `prefix` `rhs` (prefix "M_{11} = " or none) into `body`: at once when short; else its leading terms up to
 * {@link DRAW_AT_ONCE} characters, "+ ⋯", and a button that draws it all (nothing is dropped: the
 * exact sympy stays one click away). */
function renderEntry(body, prefix, rhs) {
  const terms = rhs.length > DRAW_AT_ONCE ? topLevelTerms(rhs) : [rhs];
  let shown = 0;
  let length = 0;
  while (shown < terms.length && (shown === 0 || length + terms[shown].length <= DRAW_AT_ONCE)) length += terms[shown++].length;
  if (shown === terms.length) {
    renderOnce(body, `${prefix}${rhs}`);
    return;
  }
  const head = el("div", "entry-head");
  renderOnce(head, `${prefix}${terms.slice(0, shown).join("")} + \\cdots`);
  const more = el("button", "secondary small draw-all", `Draw all ${terms.length} terms (${chars(rhs.length)} characters of LaTeX; slow)`);
  more.type = "button";
  const note = el("p", "entry-note muted", `The first ${shown} of ${terms.length} terms are drawn.`);
  note.append(" ", more);
  more.addEventListener("click", () => {
    more.disabled = true;
    more.textContent = "Drawing…";
    setTimeout(() => {  // let the button say so before the page's thread is busy
      body.replaceChildren();
      delete body.dataset.rendered;
      renderOnce(body, `${prefix}${rhs}`);
    }, 30);
  });
  body.replaceChildren(head, note);
  body.dataset.rendered = "1";
}

/** A big scalar: `lhs =` and a <details> whose summary is the size and structure (deferred:
 *  fetched with `part` the first time it is opened). */
function bigScalar(eq, tex, part) {
  const box = el("div", "big-equation");
  const lhs = el("div", "big-lhs");
  lhs.innerHTML = tex(`${eq.lhs_latex} =`, false);
  const details = el("details", "big-entry");
  const summary = el("summary", "entry-summary");
  summary.append(el("span", "entry-size", sizeText(eq.size)));
  if (eq.summary) summary.append(el("span", "entry-structure", eq.summary.text));
  if (eq.deferred) summary.append(showMark());
  const body = el("div", "entry-body");
  const tools = el("div", "entry-tools");
  const addTools = (full) => {
    tools.append(copyButton(full.sympy));
    if (full.rounded) tools.append(roundedNote());
  };
  if (!eq.deferred) addTools(eq);
  details.append(summary, body);
  details.addEventListener("toggle", async () => {
    if (!details.open || body.dataset.rendered || body.dataset.loading) return;
    body.dataset.loading = "1";
    try {
      const full = await printed(eq, part);
      renderEntry(body, "", full.latex.slice(full.lhs_latex.length + 3)); // the rhs of "lhs = rhs"
      if (eq.deferred) addTools(full);
    } catch (err) {
      body.textContent = String((err && err.message) || err);
    } finally {
      delete body.dataset.loading;
    }
  });
  const main = el("div", "big-main");
  main.append(details, tools);
  box.append(lhs, main);
  return box;
}

function sympyOf(eq, i, j) {
  const s = eq.sympy;
  return Array.isArray(s[0]) ? s[i][j] : s[i];
}

/** Entry (i, j) with its LaTeX and sympy: as sent, or (deferred) fetched with `part`. */
async function entryOf(eq, entry, i, j, part) {
  if (entry.deferred) return printed(entry, part);
  return { ...entry, sympy: entry.sympy !== undefined ? entry.sympy : sympyOf(eq, i, j) };
}

/** sympy's Matrix([...]) of the whole matrix, for the copy button under a grid. */
function matrixSympy(eq) {
  const rows = Array.isArray(eq.sympy[0]) ? eq.sympy : eq.sympy.map((e) => [e]);
  return `Matrix([${rows.map((r) => `[${r.join(", ")}]`).join(", ")}])`;
}

/** The LaTeX name of entry (i, j) of the left-hand side: [M(q)]_{12}, or [r]_{2} for a vector. */
function entryName(eq, i, j, vector) {
  return `\\left[${eq.lhs_latex}\\right]_{${vector ? i + 1 : `${i + 1}${j + 1}`}}`;
}

/** A big matrix or vector: a grid of its entries, the long ones collapsed cells that open below
 *  (deferred ones fetched with `part` when first opened). */
function bigMatrix(eq, tex, part) {
  const vector = !Array.isArray(eq.entries[0]);
  const rows = vector ? eq.entries.map((e) => [e]) : eq.entries;
  const box = el("div", "big-equation big-matrix");
  const lhs = el("div", "big-lhs");
  lhs.innerHTML = tex(`${eq.lhs_latex} =`, false);
  const table = el("table", "entry-grid");
  table.setAttribute("aria-label", `${eq.lhs}: ${eq.shape[0]}×${eq.shape[1]}; long entries are collapsed, open one to read it`);
  const opened = el("div", "opened-entries");
  const panels = new Map();
  rows.forEach((row, i) => {
    const tr = el("tr");
    row.forEach((entry, j) => {
      const td = el("td", "entry-cell");
      if (!entry.summary) {
        td.innerHTML = tex(entry.latex, false);
      } else {
        td.classList.add("collapsed");
        const button = el("button", "cell-button");
        button.type = "button";
        const id = `entry-${++uid}`;
        button.setAttribute("aria-expanded", "false");
        button.setAttribute("aria-controls", id);
        button.title = `${entry.summary.text} (${sizeText(entry.size)}). Open to read it.`;
        const where = vector ? `${i + 1}` : `${i + 1},${j + 1}`;
        button.append(el("span", "cell-index", where), el("span", "cell-terms", termsText(entry.size.terms)),
          el("span", "cell-size", lengthText(entry.size, "chars")));
        if (entry.deferred) button.append(showMark());
        button.addEventListener("click", async () => {
          let panel = panels.get(id);
          if (!panel) {
            if (button.dataset.loading) return;
            button.dataset.loading = "1";
            let full;
            try {
              full = await entryOf(eq, entry, i, j, part);
            } catch (err) {
              button.title = String((err && err.message) || err);
              return;
            } finally {
              delete button.dataset.loading;
            }
            panel = entryPanel(eq, full, entryName(eq, i, j, vector), full.sympy, id, where);
            panels.set(id, panel);
            // keep the opened entries in the grid's order
            const later = [...opened.children].find((p) => Number(p.dataset.order) > i * 1000 + j);
            panel.dataset.order = String(i * 1000 + j);
            opened.insertBefore(panel, later || null);
            panel.querySelector(".panel-close").addEventListener("click", () => {
              panel.hidden = true;
              button.setAttribute("aria-expanded", "false");
              td.classList.remove("open");
              button.focus();
            });
          } else {
            panel.hidden = !panel.hidden;
          }
          const open = !panel.hidden;
          button.setAttribute("aria-expanded", String(open));
          td.classList.toggle("open", open);
        });
        td.append(button);
      }
      tr.append(td);
    });
    table.append(tr);
  });
  const wrap = el("div", "grid-wrap");
  wrap.append(table);
  const tools = el("div", "entry-tools");
  const collapsed = eq.entries.flat().filter((e) => e.summary).length;
  const folded = collapsed ? `; ${collapsed} long ${collapsed === 1 ? "entry" : "entries"} collapsed: open one to read it` : "";
  tools.append(el("span", "grid-note", `${eq.shape[0]}×${eq.shape[1]}, ${eq.size.terms} terms in all, ${lengthText(eq.size)}${folded}.`));
  if (eq.sympy) tools.append(copyButton(matrixSympy(eq), "Copy exact sympy (whole matrix)"));
  else if (part) tools.append(wholeMatrixButton(eq, part));
  if (eq.rounded) tools.append(roundedNote());
  box.append(lhs, wrap);
  const outer = el("div", "big-matrix-box");
  outer.append(box, tools, opened);
  return outer;
}

/** A deferred matrix's "Show exact sympy (whole matrix)": fetches it, then offers its copy button. */
function wholeMatrixButton(eq, part) {
  const button = el("button", "secondary small show-matrix-sympy", "Show exact sympy (whole matrix)");
  button.type = "button";
  button.addEventListener("click", async () => {
    button.disabled = true;
    try {
      button.replaceWith(copyButton(matrixSympy(await part(eq.deferred)), "Copy exact sympy (whole matrix)"));
    } catch (err) {
      button.disabled = false;
      button.title = String((err && err.message) || err);
    }
  });
  return button;
}

/** The opened entry (i, j) of a big matrix: its summary, its LaTeX, its exact sympy. */
function entryPanel(eq, entry, name, sympy, id, where) {
  const panel = el("section", "entry-panel");
  panel.id = id;
  panel.setAttribute("aria-label", `Entry ${where} of ${eq.lhs}`);
  const head = el("div", "panel-head");
  head.append(el("span", "entry-size", `Entry ${where} · ${sizeText(entry.size)}`), el("span", "entry-structure", entry.summary.text));
  const close = el("button", "secondary small panel-close", "Close");
  close.type = "button";
  head.append(close);
  const body = el("div", "entry-body");
  renderEntry(body, `${name} = `, entry.latex);
  const tools = el("div", "entry-tools");
  tools.append(copyButton(sympy));
  if (entry.rounded) tools.append(roundedNote());
  panel.append(head, body, tools);
  return panel;
}

/** Under a small equation shown with rounded decimals: that it is rounded, and its exact sympy. */
export function roundedTools(eq) {
  const tools = el("div", "entry-tools rounded-tools");
  tools.append(el("span", "rounded-note", `≈ decimals rounded to ${ROUNDED_DIGITS} significant digits`));
  tools.append(copyButton(typeof eq.sympy === "string" ? eq.sympy : matrixSympy(eq), "Copy exact sympy"));
  return tools;
}

/** The display of one derivation equation: big ones collapsed, others as one formula; its
 *  formulas are `tex(source, display)`, typeset now (texHTML) or later (texLater). An entry
 *  opened on request is typeset at once; a deferred one is fetched first, by `part(path)`. */
export function equationNode(eq, tex = texHTML, part = null) {
  if (eq.big && eq.entries) return bigMatrix(eq, tex, part);
  if (eq.big && (typeof eq.sympy === "string" || eq.deferred)) return bigScalar(eq, tex, part);
  const node = el("div", "equation-math");
  node.innerHTML = tex(eq.latex, true);
  return node;
}
