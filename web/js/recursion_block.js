// The `recursion` block: the recursive Newton-Euler route of a tree model, live from
// POST /api/derive/newton-euler (see docs/lessons-format.md, "The recursion block").

import { api, describe } from "./api.js";
import { el } from "./dom.js";
import { texLater } from "./math.js";
import { typesetSoon } from "./typeset.js";
import { stepSection } from "./blocks.js";

/** The verdict line: do the recursion's torques equal M q̈ + C q̇ + g, how checked, and the costs. */
function verdict(answer) {
  const p = el("p", { class: "recursion-verdict", role: "status" });
  const cost = answer.cost || {};
  p.textContent =
    `${answer.agrees ? "Equal to" : "Different from"} the Euler-Lagrange torques (checked ${answer.checked}). ` +
    `Operations: ${cost.newton_euler_ops} for the recursion, ${cost.lagrange_ops} in the closed-form equations.`;
  return p;
}

/** Build a recursion block: a heading, then the chosen steps (all by default) and the verdict. */
export function buildRecursion(node, block) {
  node.append(el("p", { class: "kicker", text: `Live Newton-Euler recursion · ${block.model}` }));
  if (block.title) node.append(el("h3", { class: "step-title", text: block.title }));
  const status = el("p", { class: "status", role: "status", text: "Running the recursion…" });
  status.dataset.kind = "info";
  node.append(status);
  node.setAttribute("aria-busy", "true"); // as the plots and the identify block: a test (or a reader) can wait for it
  api("/api/derive/newton-euler", { model: block.model })
    .then((answer) => {
      const wanted = block.steps && block.steps.length ? block.steps : answer.steps.map((s) => s.id);
      const sections = wanted
        .map((id) => answer.steps.find((s) => s.id === id))
        .filter(Boolean)
        .map((step) => stepSection(step, { heading: "h4", tex: texLater }));
      status.replaceWith(...sections, verdict(answer));
      typesetSoon(node); // what is on or near the screen before the next frame, the rest as it comes near
    })
    .catch((err) => {
      status.textContent = describe(err);
      status.className = "live-error";
    })
    .finally(() => node.removeAttribute("aria-busy"));
}
