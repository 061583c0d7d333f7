// The lesson plot kind `control`: a simulation under a controller (POST /api/simulate with
// `controller`), with sliders for the gains (the `{name}` places of the controller) and for the
// parameters the controller's model believes (`controller_params`). Charts: q against the
// reference (dashed), the error q_d − q, and the controller's τ.

import { api, describe, modelInfo } from "./api.js";
import { Chart, checksum, column, debounce, formatNumber } from "./plot.js";
import { el } from "./dom.js";
import { sliderRow } from "./slider.js";
import { whenNear } from "./typeset.js";

/** The controller with every `{name}` place filled from `values`: a string that is exactly
 * `{name}` becomes the number, a longer one gets the number's text. */
export function fillController(value, values) {
  if (typeof value === "string") {
    const whole = /^\{([A-Za-z_][A-Za-z0-9_]*)\}$/.exec(value);
    if (whole && whole[1] in values) return values[whole[1]];
    return value.replace(/\{([A-Za-z_][A-Za-z0-9_]*)\}/g, (m, name) => (name in values ? `(${values[name]})` : m));
  }
  if (Array.isArray(value)) return value.map((v) => fillController(v, values));
  if (value && typeof value === "object") return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, fillController(v, values)]));
  return value;
}

function sliderGroup(title, list, into, onChange) {
  if (!list.length) return null;
  const group = el("div", { class: "slider-group" });
  const box = el("div", { class: "sliders" });
  group.append(el("p", { class: "kicker", text: title }), box);
  for (const s of list) {
    box.append(sliderRow(s, s.name, into, onChange).wrap);
  }
  return group;
}

function chartBox(label) {
  return el("div", { class: "chart", role: "img", "aria-label": label });
}

/** Build a `control` plot block into `node`. */
export function buildControlPlot(node, block) {
  const kick = el("p", { class: "kicker", text: `Control · ${block.model}` });
  node.append(kick);
  if (block.title) node.append(el("h3", { class: "step-title", text: block.title }));
  const plant = {};
  const gains = {};
  const believed = {};
  const rerun = debounce(() => run(), 250);
  for (const [title, list, into] of [
    ["Gains", block.gains || [], gains],
    ["What the controller believes (its model's parameters)", block.controller_params || [], believed],
    ["The plant", block.sliders || [], plant],
  ]) {
    const group = sliderGroup(title, list, into, rerun);
    if (group) node.append(group);
  }
  const boxes = { q: chartBox(`Coordinates of ${block.model} under the controller`), e: chartBox("Tracking error"), tau: chartBox("Controller torque") };
  const charts = {
    q: new Chart(boxes.q, { yLabel: "q (rad)", height: 230 }),
    e: new Chart(boxes.e, { yLabel: "error q_d − q", height: 180 }),
    tau: new Chart(boxes.tau, { yLabel: "τ", height: 200 }),
  };
  const note = el("p", { class: "status", role: "status" });
  node.append(boxes.q, boxes.e, boxes.tau, note);
  let controller = null;
  let runs = 0;

  async function run() {
    if (controller) controller.abort();
    controller = new AbortController();
    const mine = ++runs;
    note.textContent = "Computing…";
    note.dataset.kind = "info";
    node.setAttribute("aria-busy", "true");
    try {
      const info = await modelInfo(block.model);
      const names = info.coordinates;
      const request = {
        model: block.model,
        params: plant,
        q0: block.q0 || names.map(() => 0),
        qdot0: block.qdot0 || names.map(() => 0),
        t_final: block.t_final || 5,
        dt: block.dt || 0.005,
        integrator: block.integrator || "rk4",
        samples: block.samples || 500,
        controller: fillController(block.controller, gains),
      };
      if (Object.keys(believed).length) request.controller_params = believed;
      if (block.quantities) request.quantities = block.quantities;
      const r = await api("/api/simulate", request, { signal: controller.signal });
      if (mine !== runs) return;
      const qs = names.map((c, k) => ({ name: c, values: column(r.q, k), color: k }));
      if (r.reference) names.forEach((c, k) => qs.push({ name: `${c} wanted`, values: column(r.reference, k), dash: true, color: k }));
      charts.q.update(r.t, qs);
      boxes.e.hidden = !r.error;
      if (r.error) {
        // tiny errors (exact computed torque) are drawn in a power of ten the axis can label
        const peak = Math.max(...r.error.flat().map(Math.abs));
        const p = peak > 0 && peak < 0.01 ? Math.floor(Math.log10(peak)) : 0;
        const unit = p ? ` (×1e${p} rad)` : "";
        charts.e.update(r.t, names.map((c, k) => ({ name: `error ${c}${unit}`, values: column(r.error, k).map((v) => v / 10 ** p), color: k })));
      }
      const width = r.tau[0].length;
      const tauNames = width === names.length ? names.map((c) => `τ ${c}`) : info.inputs || [];
      charts.tau.update(r.t, tauNames.map((c, k) => ({ name: c, values: column(r.tau, k), color: k })));
      node.dataset.updated = String(mine);
      node.dataset.checksum = checksum(qs.map((s) => s.values));
      const parts = [];
      if ("switch_time" in r) {
        node.dataset.switchTime = String(r.switch_time);
        parts.push(r.switch_time == null ? "The controller never switched." : `Switched at t = ${formatNumber(r.switch_time)} s.`);
      }
      if (r.error) {
        const last = r.error[r.error.length - 1].map(Math.abs);
        parts.push(`Error at the end: ${last.map(formatNumber).join(", ")} rad.`);
      }
      note.textContent = parts.join(" ");
    } catch (err) {
      if (err && err.name === "AbortError") return;
      note.textContent = describe(err);
      note.dataset.kind = "error";
    } finally {
      if (mine === runs) node.removeAttribute("aria-busy");
    }
  }
  whenNear(node, () => runs || run()); // the first simulation when the plot is about to be seen
}
