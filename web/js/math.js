// KaTeX rendering (window.katex, loaded from /static/vendor/katex/) and a tiny renderer for
// the engine's step texts: paragraphs, **bold**, `code` and $…$ / $$…$$ math.

const katex = () => window.katex;

const OPTIONS = { throwOnError: false, strict: "ignore", trust: false, output: "htmlAndMathml" };

/** The formulas not typeset yet: the lesson text's .math elements (their text is the TeX) and
 *  the stand-ins of texLater(). */
export const PENDING_MATH = ".math.inline:not([data-rendered]), .math.display:not([data-rendered]), .tex-later";

/** Typeset one pending formula: a .math element in place, a texLater() stand-in replaced by
 *  exactly what texHTML() would have given. */
export function typesetElement(el) {
  if (!katex() || el.dataset.rendered) return;
  if (el.classList.contains("tex-later")) {
    el.outerHTML = texHTML(el.textContent, el.dataset.display === "1");
    return;
  }
  const tex = el.textContent;
  el.dataset.tex = tex;
  katex().render(tex, el, { ...OPTIONS, displayMode: el.classList.contains("display") });
  el.dataset.rendered = "1";
  keepPunctuation(el);
}

/** Render every pending formula under `root` now (see PENDING_MATH). */
export function renderMath(root) {
  if (!katex()) return;
  for (const el of root.querySelectorAll(PENDING_MATH)) typesetElement(el);
}

/** Keep "$x$." together: move punctuation that follows inline math into a no-wrap span. */
function keepPunctuation(el) {
  const next = el.nextSibling;
  if (!el.classList.contains("inline") || !next || next.nodeType !== Node.TEXT_NODE) return;
  if ((el.dataset.tex || "").length > 30) return; // a long formula must stay free to break inside
  const m = /^[.,;:!?)\]]+/.exec(next.textContent);
  if (!m) return;
  next.textContent = next.textContent.slice(m[0].length);
  const wrap = document.createElement("span");
  wrap.className = "nowrap";
  el.replaceWith(wrap);
  wrap.append(el, document.createTextNode(m[0]));
}

/** HTML of a formula to be typeset later (typeset.js, renderMath): its TeX as text until then. */
export function texLater(tex, display = true) {
  return `<span class="tex-later" data-display="${display ? "1" : ""}">${escapeHTML(tex)}</span>`;
}

/** HTML of one formula. */
export function texHTML(tex, display = true) {
  if (!katex()) return `<code>${escapeHTML(tex)}</code>`;
  return katex().renderToString(tex, { ...OPTIONS, displayMode: display });
}

export function escapeHTML(text) {
  return String(text)
    .replace(/&/g, "&amp;")
    .replace(/</g, "&lt;")
    .replace(/>/g, "&gt;")
    .replace(/"/g, "&quot;");
}

function inline(text, tex) {
  const parts = String(text).split(/(\$\$[^$]+\$\$|\$[^$\n]+\$|`[^`]+`)/);
  return parts
    .map((part, i) => {
      if (i % 2 === 0) {
        return escapeHTML(part).replace(/\*\*([^*]+)\*\*/g, "<strong>$1</strong>").replace(/\*([^*\s][^*]*)\*/g, "<em>$1</em>");
      }
      if (part.startsWith("$$")) return tex(part.slice(2, -2), true);
      if (part.startsWith("$")) return tex(part.slice(1, -1), false);
      return `<code>${escapeHTML(part.slice(1, -1))}</code>`;
    })
    .join("");
}

/** Light Markdown (paragraphs, bold, code, math) as HTML; everything else is escaped. The math
 *  is `tex(source, display)`: typeset now (texHTML) or later (texLater). */
export function richText(text, tex = texHTML) {
  return String(text || "")
    .split(/\n\s*\n/)
    .filter((p) => p.trim())
    .map((p) => `<p>${inline(p.trim(), tex)}</p>`)
    .join("");
}
