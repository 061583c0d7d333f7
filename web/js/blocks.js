// The live blocks of a lesson page: derive, exercise, plot, scene, note, concept (see docs/lessons-format.md).

import { api, derivation, describe, url } from "./api.js";
import { escapeHTML, renderMath, richText, texHTML, texLater } from "./math.js";
import { typeset, typesetSoon, whenNear } from "./typeset.js";
import { equationNode, roundedTools } from "./entries.js";
import { buildPlot } from "./plot_block.js";
import { el, kicker, nextId, status } from "./dom.js";
import * as classroom from "./classroom.js";
import * as progress from "./progress.js";
import { buildRecursion } from "./recursion_block.js";
import { buildIdentify } from "./identify_block.js";

/** An equation's note: TeX when it looks like TeX (c_{jik}, \dot q) and has no $, else light Markdown. */
function noteHTML(note, tex) {
  return !note.includes("$") && /\\[a-zA-Z]+|[_^]\{/.test(note) ? tex(note, false) : richText(note, tex);
}

/** HTML of one derivation step: title, text and its equations (all, or the `only` lhs names);
 *  its formulas are `tex(source, display)`: typeset now (texHTML, the default) or later (texLater);
 *  `part(path)` fetches a part an outline deferred (see entries.js). */
export function equationItems(step, only, tex = texHTML, part = null) {
  const eqs = only && only.length ? step.equations.filter((e) => only.includes(e.lhs)) : step.equations;
  return eqs.map((eq) => {
    const li = el("li", { class: "equation", "data-lhs": eq.lhs });
    if (eq.big) li.append(equationNode(eq, tex, part)); // collapsed by its summary, opened on demand
    else li.innerHTML = tex(eq.latex, true);
    if (eq.rounded && !eq.big) li.append(roundedTools(eq)); // the exact fractions one click away
    if (eq.note) li.append(el("div", { class: "equation-note" }, noteHTML(eq.note, tex)));
    return li;
  });
}

export function stepSection(step, { only, heading = "h3", tex = texHTML, part = null } = {}) {
  const section = el("section", { class: "step", "data-step": step.id });
  section.append(el(heading, { class: "step-title", text: step.title }));
  section.append(el("div", { class: "step-text" }, richText(step.text, tex)));
  const list = el("ol", { class: "equations" });
  list.append(...equationItems(step, only, tex, part));
  section.append(list);
  return section;
}

// ---- derive ---------------------------------------------------------------------------------

// A derive block with `gate` shows the answer of that exercise: it stays closed (nothing fetched)
// until the student has attempted the exercise (a check answered in this browser, or attempts in
// the class's /api/me progress) or presses Reveal (POST /api/reveal, recorded for a joined
// student). The exercise announces each answered check by the "lagrangelab:exercise-attempted"
// event; reveals are remembered in localStorage["lagrangelab:revealed"] ({slug: {id: time}}).
const REVEALED_KEY = "lagrangelab:revealed";
export const ATTEMPTED_EVENT = "lagrangelab:exercise-attempted";

function revealedHere(slug, id) {
  try {
    const data = JSON.parse(localStorage.getItem(REVEALED_KEY) || "{}");
    return Boolean(data && data[slug] && data[slug][id]);
  } catch (_) {
    return false;
  }
}

function rememberReveal(slug, id) {
  try {
    const data = JSON.parse(localStorage.getItem(REVEALED_KEY) || "{}") || {};
    data[slug] = { ...(data[slug] || {}), [id]: new Date().toISOString() };
    localStorage.setItem(REVEALED_KEY, JSON.stringify(data));
  } catch (_) {
    /* storage full or disabled: only not remembered */
  }
}

/** Has this browser attempted exercise `id` (a wrong try counted, or solved) or revealed its derivation? */
function attemptedHere(slug, id) {
  return progress.tries(slug, id).wrong > 0 || Boolean(progress.solved(slug, id)) || revealedHere(slug, id);
}

function buildDerive(node, block, slug) {
  const heading = () => kicker(`Live derivation · ${block.model_name || block.model}`);
  buildGated(node, block, slug, { what: "derivation", heading, open: () => openDerive(node, block) });
}

/** A block that may show exercise `block.gate`'s answer: built by `open()` at once, or closed
 *  (nothing fetched, `heading()` and a Reveal button) until the exercise is attempted or revealed. */
function buildGated(node, block, slug, { what, heading, open: build }) {
  if (!block.gate || attemptedHere(slug, block.gate)) {
    if (block.gate) node.dataset.gate = "open";
    build();
    return;
  }
  const gate = block.gate;
  const exercise = document.querySelector(`.live[data-kind="exercise"][data-id="${CSS.escape(gate)}"]`);
  const where = exercise && node.compareDocumentPosition(exercise) & Node.DOCUMENT_POSITION_PRECEDING ? "above" : "below";
  const closed = el("div", { class: "gate", "data-gate": gate });
  const message = el("p", { class: "gate-text" });
  message.append("Derive it yourself first: ");
  const link = el("a", { href: "#", text: `try the exercise ${where}` });
  link.addEventListener("click", (event) => {
    event.preventDefault();
    if (!exercise) return;
    exercise.scrollIntoView({ block: "center" });
    const input = exercise.querySelector("input.answer");
    if (input) input.focus();
  });
  message.append(link, ` — or reveal the ${what}.`);
  const reveal = el("button", { type: "button", class: "button secondary", text: `Reveal the ${what}` });
  const note = el("p", { class: "status", role: "status" });
  closed.append(message, reveal, note);
  node.append(heading(), closed);
  node.dataset.gate = "closed";
  let opened = false;
  const open = () => {
    if (opened) return;
    opened = true;
    document.removeEventListener(ATTEMPTED_EVENT, onAttempt);
    node.replaceChildren();
    node.dataset.gate = "open";
    build();
    typeset(node);
  };
  const onAttempt = (event) => {
    if (event.detail && event.detail.id === gate) open();
  };
  document.addEventListener(ATTEMPTED_EVENT, onAttempt);
  reveal.addEventListener("click", async () => {
    reveal.disabled = true;
    status(note, "Opening…");
    try {
      await api("/api/reveal", { exercise: gate });
      rememberReveal(slug, gate);
      open();
    } catch (err) {
      status(note, describe(err), "error");
      reveal.disabled = false;
    }
  });
  classroom.me().then((me) => {
    const mine = me && me.progress ? me.progress[gate] : null;
    if (mine && mine.attempts > 0) open();
  });
}

function openDerive(node, block) {
  node.append(kicker(`Live derivation · ${block.model_name || block.model}`));
  const title = el("h3", { class: "step-title", text: block.title || "Deriving…" });
  const text = el("div", { class: "step-text" });
  const list = el("ol", { class: "equations", "aria-live": "polite" });
  const controls = el("div", { class: "controls" });
  const note = el("p", { class: "status", role: "status" });
  node.append(title, text, list, controls, note);
  status(note, "Deriving the equations…");
  derivation(block.model)
    .then((d) => {
      const step = d.steps.find((s) => s.id === block.step);
      if (!step) {
        const ids = d.steps.map((s) => s.id).join(", ");
        throw new Error(`This lesson asks for step '${block.step}', which the derivation of ${block.model} does not have (it has: ${ids}).`);
      }
      if (!block.title) title.textContent = step.title;
      text.innerHTML = richText(step.text, texLater); // typeset below when on or near the screen
      const items = equationItems(step, block.equations, texLater);
      if (block.equations && items.length < block.equations.length) {
        const missing = block.equations.filter((lhs) => !items.some((li) => li.dataset.lhs === lhs));
        status(note, `Not shown by this step: ${missing.join(", ")}.`, "error");
      } else {
        status(note, "");
      }
      list.append(...items);
      if (block.reveal && items.length > 1) {
        items.forEach((li, i) => (li.hidden = i > 0));
        let shown = 1;
        const next = el("button", { type: "button", class: "button", text: `Next equation (1 of ${items.length})` });
        const all = el("button", { type: "button", class: "button secondary", text: "Show all" });
        const update = () => {
          items.forEach((li, i) => (li.hidden = i >= shown));
          next.textContent = `Next equation (${shown} of ${items.length})`;
          next.disabled = all.disabled = shown >= items.length;
        };
        next.addEventListener("click", () => {
          shown += 1;
          update(); // the list is aria-live: the new equation is announced; focus stays on the button
          if (shown >= items.length) {
            items[shown - 1].setAttribute("tabindex", "-1");
            items[shown - 1].focus();
          }
        });
        all.addEventListener("click", () => {
          shown = items.length;
          update();
        });
        controls.append(next, all);
        node.classList.add("revealing");
      }
      typesetSoon(node); // before the next frame: a derivation on the screen never shows its TeX
    })
    .catch((err) => status(note, describe(err), "error"));
}

// ---- exercise -------------------------------------------------------------------------------

/** Put an exercise's numbers (`values`: name → number) into its prompt's `{name}` places (text
 *  outside the math only) and into the "numbers" line under it. */
function showNumbers(prompt, line, block, values, own) {
  if (!prompt.dataset.template) prompt.dataset.template = block.prompt_html || "";
  prompt.innerHTML = prompt.dataset.template;
  const walker = document.createTreeWalker(prompt, NodeFilter.SHOW_TEXT);
  for (let text = walker.nextNode(); text; text = walker.nextNode()) {
    if (text.parentElement.closest(".math")) continue;
    text.textContent = text.textContent.replace(/\{([A-Za-z][A-Za-z0-9_]*)\}/g, (m, name) => (name in values ? String(values[name]) : m));
  }
  typeset(prompt);
  const list = Object.keys(block.variant).map((name) => `${name} = ${values[name]}`).join(", ");
  line.textContent = own ? `Your numbers: ${list}.` : `The numbers: ${list} (join a class to get your own).`;
}

/** The hint of an exercise, fetched from the server on request: {node, available(bool)}. */
function buildHint(block, slug) {
  const node = el("div", { class: "hint" });
  const button = el("button", { type: "button", class: "button secondary", text: "Show a hint" });
  const note = el("p", { class: "hint-note muted", role: "status" });
  const body = el("div", { class: "hint-text", hidden: true });
  node.append(button, note, body);
  button.addEventListener("click", async () => {
    button.disabled = true;
    try {
      const me = await classroom.me();
      const token = progress.tries(slug, block.id).token;
      const result = await api("/api/hint", me || !token ? { exercise: block.id } : { exercise: block.id, tries_token: token });
      body.innerHTML = result.hint;
      renderMath(body);
      body.hidden = false;
      button.hidden = true;
      note.textContent = "";
    } catch (err) {
      note.textContent = describe(err);
    } finally {
      button.disabled = false;
    }
  });
  return {
    node,
    available(yes) {
      if (body.hidden) note.textContent = yes ? "A hint is available." : "";
    },
  };
}

function buildExercise(node, block, slug) {
  const inputId = nextId("answer");
  const feedbackId = nextId("feedback");
  const head = el("div", { class: "block-head" });
  head.append(kicker("Exercise"));
  const badge = el("span", { class: "badge", text: "Solved", hidden: true });
  head.append(badge);
  node.append(head);
  const prompt = el("div", { class: "prompt" }, block.prompt_html || "");
  node.append(prompt);
  const numbers = block.variant ? el("p", { class: "variant-numbers" }) : null;
  if (numbers) {
    node.append(numbers);
    showNumbers(prompt, numbers, block, block.defaults || {}, false);
  }
  const form = el("form", { class: "answer-form", novalidate: true });
  form.append(el("label", { for: inputId, text: "Your answer" }));
  const row = el("div", { class: "answer-row" });
  const input = el("input", {
    id: inputId,
    type: "text",
    class: "answer",
    autocomplete: "off",
    autocapitalize: "off",
    spellcheck: "false",
    "aria-describedby": feedbackId,
    placeholder: block.symbols && block.symbols.length ? `an expression in ${block.symbols.slice(0, 5).join(", ")}` : "an expression, e.g. m*l**2*theta_dot**2/2",
  });
  const button = el("button", { type: "submit", class: "button", text: "Check" });
  row.append(input, button);
  form.append(row);
  node.append(form);
  if (block.symbols && block.symbols.length) {
    const names = block.symbols.map((s) => `<code>${escapeHTML(s)}</code>`).join(" ");
    node.append(
      el("p", { class: "symbols" }, `Symbols you may use: ${names}. Write products with <code>*</code>, powers with <code>**</code>; functions such as <code>sin</code>, <code>cos</code>, <code>sqrt</code>.`),
    );
  }
  // the hint: asked of the server, which sends it after the attempts the class sets
  // (without a class: after one wrong try, proven by the signed tries token)
  const hint = block.has_hint ? buildHint(block, slug) : null;
  if (hint) node.append(hint.node);
  const feedback = el("div", { id: feedbackId, class: "feedback", role: "status", "aria-live": "polite" });
  node.append(feedback);
  const record = el("p", { class: "recorded muted", hidden: true });
  node.append(record);
  const showRecord = (attempts, left, solved) => {
    const parts = [`Recorded for your class · attempt ${attempts}`];
    if (left != null) parts.push(`${left} attempt${left === 1 ? "" : "s"} left`);
    record.textContent = parts.join(" · ");
    record.hidden = false;
    if (left === 0 && !solved) {
      input.disabled = true;
      button.disabled = true;
    }
  };
  classroom.me().then((me) => {
    if (!me) return;
    node.dataset.class = me.class.code;
    const mine = me.progress[block.id] || { attempts: 0, solved: false };
    if (hint) hint.available(mine.attempts >= (me.class.hint_after || 0));
    if (numbers && me.variants && me.variants[block.id]) showNumbers(prompt, numbers, block, me.variants[block.id], true);
    if (block.has_solution) showTries(me);
    if (mine.solved) {
      markSolved();
      feedback.dataset.kind = "correct";
      feedback.textContent = "You solved this one (recorded for your class).";
    }
    if (mine.attempts) {
      const max = me.class.max_attempts;
      showRecord(mine.attempts, max == null ? null : Math.max(0, max - mine.attempts), mine.solved);
    }
  });
  // the worked solution: the server sends it with the answer to the third wrong try (a study aid)
  const triesNote = el("p", { class: "tries", hidden: !block.has_solution });
  const solution = el("details", { class: "solution", hidden: true });
  const solutionBody = el("div", { class: "solution-text" });
  solution.append(el("summary", { text: "Worked solution" }), solutionBody);
  node.append(triesNote, solution);
  const showTries = (me) => {
    const { wrong, solution: html } = progress.tries(slug, block.id);
    if (html) {
      triesNote.hidden = true;
      return;
    }
    if (me) {
      // a class decides: after its number of recorded wrong attempts, or when the attempts run out
      const after = me.class.solution_after;
      triesNote.textContent = after == null
        ? "Your class opens the worked solution when your attempts run out."
        : `Your class opens the worked solution after ${after} wrong attempt${after === 1 ? "" : "s"}.`;
      return;
    }
    const left = Math.max(0, 3 - wrong);
    triesNote.textContent = wrong
      ? `${wrong} wrong ${wrong === 1 ? "try" : "tries"} so far; a worked solution opens after ${left} more.`
      : "A worked solution opens after three wrong tries.";
  };
  const showSolution = (html, open) => {
    solutionBody.innerHTML = html;
    renderMath(solutionBody);
    solution.hidden = false;
    solution.open = open;
    triesNote.hidden = true;
  };
  if (block.has_solution) {
    const earlier = progress.tries(slug, block.id).solution;
    if (earlier) showSolution(earlier, false);
    else showTries();
  }
  const markSolved = () => {
    node.classList.add("solved");
    badge.hidden = false;
  };
  const saved = progress.solved(slug, block.id);
  if (saved) {
    markSolved();
    if (saved.answer) input.value = saved.answer;
    feedback.dataset.kind = "correct";
    feedback.textContent = "You solved this one already.";
  }
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const answer = input.value.trim();
    if (!answer) {
      feedback.dataset.kind = "error";
      feedback.textContent = "Type an expression first.";
      input.focus();
      return;
    }
    button.disabled = true;
    feedback.dataset.kind = "info";
    feedback.textContent = "Checking…";
    try {
      const me = await classroom.me();
      const token = progress.tries(slug, block.id).token;
      const request = me || !token ? { exercise: block.id, answer } : { exercise: block.id, answer, tries_token: token };
      const result = await api("/api/check", request);
      if (result.recorded) showRecord(result.attempts, result.attempts_left, result.solved || result.correct);
      if (result.tries_token) progress.saveTries(slug, block.id, result.tries_token, result.wrong);
      if (hint && result.hint_available !== undefined) hint.available(result.hint_available);
      feedback.dataset.kind = result.correct ? "correct" : "wrong";
      feedback.textContent = result.feedback || (result.correct ? "Correct." : "Not yet.");
      input.setAttribute("aria-invalid", result.correct ? "false" : "true");
      if (!result.correct && !result.tries_token) progress.recordWrong(slug, block.id);
      document.dispatchEvent(new CustomEvent("lagrangelab:exercise-attempted", { detail: { id: block.id } }));
      if (result.solution) {
        progress.saveSolution(slug, block.id, result.solution);
        showSolution(result.solution, true);
      } else if (block.has_solution) {
        showTries(me);
      }
      if (result.correct) {
        progress.markSolved(slug, block.id, answer);
        markSolved();
        document.dispatchEvent(new CustomEvent("lagrangelab:progress"));
      }
    } catch (err) {
      feedback.dataset.kind = "error";
      feedback.textContent = describe(err);
      if (err.code === "no_attempts_left") input.disabled = true;
    } finally {
      button.disabled = input.disabled;
    }
  });
}

// ---- concept check ---------------------------------------------------------------------------

function buildConcept(node, block, slug) {
  const head = el("div", { class: "block-head" });
  head.append(kicker(block.style === "truefalse" ? "Concept check · true or false" : "Concept check"));
  const badge = el("span", { class: "badge", text: "Answered", hidden: true });
  head.append(badge);
  node.append(head);
  const promptId = nextId("concept");
  const feedbackId = nextId("feedback");
  node.append(el("div", { class: "prompt", id: promptId }, block.prompt_html || ""));
  const form = el("form", { class: "concept-form", novalidate: true });
  const group = el("fieldset", { class: "choices", "aria-labelledby": promptId, "aria-describedby": feedbackId });
  const name = nextId("choice");
  const radios = (block.choices_html || []).map((html, i) => {
    const label = el("label", { class: "choice" });
    const radio = el("input", { type: "radio", name, value: String(i) });
    label.append(radio, el("span", { class: "choice-text" }, html));
    group.append(label);
    return radio;
  });
  const button = el("button", { type: "submit", class: "button", text: "Check" });
  const row = el("div", { class: "controls" });
  row.append(button);
  form.append(group, row);
  node.append(form);
  const feedback = el("div", { id: feedbackId, class: "feedback concept-feedback", role: "status", "aria-live": "polite" });
  node.append(feedback);
  const show = (answer) => {
    feedback.dataset.kind = answer.correct ? "correct" : "wrong";
    feedback.innerHTML = `<p class="verdict">${answer.correct ? "Right." : "Not quite."}</p>${answer.explanation || ""}`;
    renderMath(feedback);
    radios.forEach((r, i) => r.closest(".choice").classList.toggle("picked", i === answer.choice));
    node.classList.toggle("answered-right", Boolean(answer.correct));
    badge.textContent = answer.correct ? "Answered" : "Tried";
    badge.hidden = false;
  };
  const saved = progress.conceptAnswer(slug, block.id);
  if (saved && radios[saved.choice]) {
    radios[saved.choice].checked = true;
    show(saved);
  }
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const picked = radios.findIndex((r) => r.checked);
    if (picked < 0) {
      feedback.dataset.kind = "error";
      feedback.textContent = "Pick one of the answers first.";
      return;
    }
    button.disabled = true;
    feedback.dataset.kind = "info";
    feedback.textContent = "Checking…";
    try {
      const result = await api("/api/concept-check", { id: block.id, choice: picked });
      const answer = { choice: picked, correct: result.correct, explanation: result.explanation };
      progress.saveConceptAnswer(slug, block.id, picked, result.correct, result.explanation);
      show(answer);
      if (result.recorded) {
        // a joined student: the answer counts for the class like an exercise's
        const note = node.querySelector(".recorded") || node.appendChild(el("p", { class: "recorded muted" }));
        const left = result.attempts_left == null ? "" : ` · ${result.attempts_left} left`;
        note.textContent = `Recorded for your class · attempt ${result.attempts}${left}`;
      }
      document.dispatchEvent(new CustomEvent("lagrangelab:concept", { detail: { id: block.id, choice: picked, correct: result.correct } }));
    } catch (err) {
      feedback.dataset.kind = "error";
      feedback.textContent = describe(err);
    } finally {
      button.disabled = false;
    }
  });
}
// ---- scene and note ---------------------------------------------------------------------------

let sceneList = null;
function scenes() {
  if (!sceneList) sceneList = api("/api/scenes").catch(() => []);
  return sceneList;
}

function buildScene(node, block) {
  node.append(kicker(`3D scene · ${block.model}`));
  const box = el("div", { class: "scene-box" });
  box.style.height = `${block.height || 420}px`;
  node.append(box);
  whenNear(box, () => showScene(node, box, block)); // a scene's client is a big script: loaded when it is about to be seen
}

function showScene(node, box, block) {
  scenes().then((list) => {
    const entry = Array.isArray(list) ? list.find((s) => s.id === block.model) : null;
    if (!entry) {
      box.append(el("p", { class: "placeholder", text: `The 3D scene of ${block.model} is not available on this server.` }));
      return;
    }
    const href = url(entry.url || `/scene/${encodeURIComponent(block.model)}/`);
    const frame = el("iframe", { src: href, title: `3D scene of ${block.model}`, loading: "lazy" });
    box.append(frame);
    const open = el("a", { href, target: "_blank", rel: "noopener", class: "scene-open", text: "Open the 3D scene in its own tab (more room for the controls)" });
    const line = el("p", { class: "scene-link" });
    line.append(open);
    node.append(line);
  });
}

function buildNote(node, block, slug) {
  const heading = () => el("h3", { class: "note-title", text: block.title || "Note" });
  buildGated(node, block, slug, { what: "explanation", heading, open: () => openNote(node, block, slug) });
}

/** The note's text: in the lesson, or (a gated note) asked of the server once it may open. */
function openNote(node, block, slug) {
  const aside = el("aside", { class: "note" });
  if (block.title) aside.append(el("h3", { class: "note-title", text: block.title }));
  const text = el("div", { class: "note-text" }, block.text_html || "");
  aside.append(text);
  node.append(aside);
  if (!block.gate) return;
  const path = `/api/lessons/${encodeURIComponent(slug)}/notes/${encodeURIComponent(block.id)}`;
  api(path).then((answer) => {
    text.innerHTML = answer.text_html;
    typeset(text);
  }).catch((err) => {
    text.replaceChildren(el("p", { class: "live-error", text: describe(err) }));
  });
}

function buildError(node, block) {
  node.append(
    el("p", { class: "live-error", role: "note" }, `<strong>Problem in this lesson</strong> (line ${block.line}): ${escapeHTML(block.error)}`),
  );
}

const BUILDERS = { derive: buildDerive, exercise: buildExercise, plot: buildPlot, scene: buildScene, note: buildNote, concept: buildConcept, recursion: buildRecursion, identify: buildIdentify };

/** Build the block described by `block` into the placeholder `node`; its math is typeset by the
 *  caller (lesson.js: typeset(), once for the page, after every block is built). */
export function buildBlock(node, block, slug) {
  node.classList.add("live-block", `live-${block.kind}`);
  node.replaceChildren();
  if (block.error || !BUILDERS[block.kind]) {
    buildError(node, block.error ? block : { ...block, error: `Unknown block kind '${block.kind}'.` });
    if (!block.model || !BUILDERS[block.kind]) return;
  }
  try {
    BUILDERS[block.kind](node, block, slug);
  } catch (err) {
    buildError(node, { ...block, error: describe(err) });
  }
}
