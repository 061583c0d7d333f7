// A labelled range slider with its value beside it, as the live blocks draw their parameters,
// gains and excitation: one row of `.slider`.

import { el, nextId } from "./dom.js";
import { formatNumber } from "./plot.js";

/** A slider row for `s` ({name, min, max, value}; 100 steps) labelled `label`: `into[s.name]`
 * holds its value (set now and on every move), then `onInput()` runs. Returns {wrap, input}. */
export function sliderRow(s, label, into, onInput) {
  const id = nextId("slider");
  const wrap = el("div", { class: "slider" });
  const input = el("input", { id, type: "range", min: s.min, max: s.max, step: (s.max - s.min) / 100, value: s.value });
  const out = el("output", { for: id, text: formatNumber(s.value) });
  input.dataset.name = s.name;
  wrap.append(el("label", { for: id, text: label }), input, out);
  into[s.name] = s.value;
  input.addEventListener("input", () => {
    into[s.name] = Number(input.value);
    out.textContent = formatNumber(input.value);
    onInput();
  });
  return { wrap, input };
}
