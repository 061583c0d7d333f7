// Big expressions shown so that a person can read them (a spatial arm's M has entries of
// thousands of characters): a one-line summary (size, structure, symbols) until opened, the
// full LaTeX rendered only when opened, and the exact sympy text one click away. A big matrix
// is a grid: its small entries shown, its long ones collapsed cells that open below the grid.
// Nothing is dropped: every entry opens, and "Copy" gives the exact expression.
//
// The fields read are the derivation's (docs/contract.md): `big`, `size`, `summary`, `rounded`,
// `shape`, `entries`.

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

/** The size of one expression in words: "208 terms · 12.7k characters". */
export function sizeText(size) {
  if (!size) return "";
  const terms = size.terms === 1 ? "1 term" : `${size.terms} terms`;
  return `${terms} · ${chars(size.latex_chars)} characters`;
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

/** A big scalar: `lhs =` and a <details> whose summary is the size and structure. */
function bigScalar(eq, tex) {
  const box = el("div", "big-equation");
  const lhs = el("div", "big-lhs");
  lhs.innerHTML = tex(`${eq.lhs_latex} =`, false);
  const details = el("details", "big-entry");
  const summary = el("summary", "entry-summary");
  summary.append(el("span", "entry-size", sizeText(eq.size)));
  if (eq.summary) summary.append(el("span", "entry-structure", eq.summary.text));
  const body = el("div", "entry-body");
  const tools = el("div", "entry-tools");
  tools.append(copyButton(eq.sympy));
  if (eq.rounded) tools.append(roundedNote());
  details.append(summary, body);
  details.addEventListener("toggle", () => {
    if (details.open) renderOnce(body, eq.latex.slice(eq.lhs_latex.length + 3)); // the rhs of "lhs = rhs"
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

/** sympy's Matrix([...]) of the whole matrix, for the copy button under a grid. */
function matrixSympy(eq) {
  const rows = Array.isArray(eq.sympy[0]) ? eq.sympy : eq.sympy.map((e) => [e]);
  return `Matrix([${rows.map((r) => `[${r.join(", ")}]`).join(", ")}])`;
}

/** The LaTeX name of entry (i, j) of the left-hand side: [M(q)]_{12}, or [r]_{2} for a vector. */
function entryName(eq, i, j, vector) {
  return `\\left[${eq.lhs_latex}\\right]_{${vector ? i + 1 : `${i + 1}${j + 1}`}}`;
}

/** A big matrix or vector: a grid of its entries, the long ones collapsed cells that open below. */
function bigMatrix(eq, tex) {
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
        button.append(el("span", "cell-index", where), el("span", "cell-terms", entry.size.terms === 1 ? "1 term" : `${entry.size.terms} terms`),
          el("span", "cell-size", `${chars(entry.size.latex_chars)} chars`));
        button.addEventListener("click", () => {
          let panel = panels.get(id);
          if (!panel) {
            panel = entryPanel(eq, entry, entryName(eq, i, j, vector), sympyOf(eq, i, j), id, where);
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
  tools.append(el("span", "grid-note", `${eq.shape[0]}×${eq.shape[1]}, ${eq.size.terms} terms in all, ${chars(eq.size.latex_chars)} characters${folded}.`));
  tools.append(copyButton(matrixSympy(eq), "Copy exact sympy (whole matrix)"));
  if (eq.rounded) tools.append(roundedNote());
  box.append(lhs, wrap);
  const outer = el("div", "big-matrix-box");
  outer.append(box, tools, opened);
  return outer;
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
  renderOnce(body, `${name} = ${entry.latex}`);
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
 *  opened on request is typeset at once. */
export function equationNode(eq, tex = texHTML) {
  if (eq.big && eq.entries) return bigMatrix(eq, tex);
  if (eq.big && typeof eq.sympy === "string") return bigScalar(eq, tex);
  const node = el("div", "equation-math");
  node.innerHTML = tex(eq.latex, true);
  return node;
}
