// The `identify` block (docs/lessons-format.md): excite a simulated arm, add noise, and recover its
// base parameters by least squares, live. Sliders set the excitation's amplitude and frequency
// (names that stand for numbers in the block's trajectory) and the noise σ; switches say which
// friction and rotor effects the simulated arm has and which the fit models. Each change calls
// POST /api/identify/excite, then POST /api/identify, and shows Θ_b true / estimated / ± std,
// the condition number of W, the residual, and measured against predicted τ.

import { api, describe } from "./api.js";
import { Chart, column, debounce, formatNumber } from "./plot.js";
import { el } from "./dom.js";
import { sliderRow } from "./slider.js";
import { whenNear } from "./typeset.js";

const EFFECT_LABELS = { viscous: "viscous friction", coulomb: "Coulomb friction", rotor: "rotor inertia" };

let uid = 0;
const nextId = (prefix) => `${prefix}-identify-${++uid}`;

/** The trajectory with each slider name replaced by its value (in parentheses). */
export function substitute(trajectory, values) {
  const names = Object.keys(values).sort((a, b) => b.length - a.length);
  if (!names.length) return trajectory.slice();
  const pattern = new RegExp(`\\b(${names.join("|")})\\b`, "g");
  return trajectory.map((text) => text.replace(pattern, (name) => `(${values[name]})`));
}

/** A parameter name as the engine prints it, for reading: `**` as ^, `*` as ·. */
export function readable(name) {
  return name.replace(/\*\*/g, "^").replace(/\*/g, "·");
}

/** The terms of a grouped name without its rotor terms (`… + rotor_q1`), for matching names. */
function withoutRotor(name) {
  return name.split(" + ").filter((term) => !/^rotor_/.test(term)).join(" + ");
}

/** The true value of the fit's parameter `name` from the excitation's `theta`: by name; a rotor
 * term merged on one side only (the arm has a rotor the fit does not model, or the other way
 * round) matches without it; a friction or rotor column the arm lacks is truly 0. */
export function trueValue(name, theta) {
  if (name in theta) return theta[name];
  const bare = withoutRotor(name);
  for (const [other, value] of Object.entries(theta)) if (withoutRotor(other) === bare && bare) return value;
  if (/^(viscous|coulomb|rotor)_/.test(name)) return 0;
  return null;
}

function switchGroup(legend, which, effects, on, onChange) {
  const group = el("fieldset", { class: "identify-switches", "data-switches": which });
  group.append(el("legend", { text: legend }));
  for (const effect of effects) {
    const id = nextId(which);
    const box = el("input", { id, type: "checkbox", "data-effect": effect.name });
    box.checked = on.has(effect.name);
    box.addEventListener("change", () => {
      if (box.checked) on.add(effect.name);
      else on.delete(effect.name);
      onChange();
    });
    const label = el("label", { for: id, text: ` ${EFFECT_LABELS[effect.name] || effect.name}` });
    label.prepend(box);
    label.style.whiteSpace = "nowrap"; // a switch and its words stay on one line
    label.style.display = "inline-block";
    label.style.marginRight = "1rem";
    group.append(label, document.createTextNode(" "));
  }
  return group;
}

function resultTable(result, theta) {
  const table = el("table", { class: "identify-table" });
  table.append(el("caption", { text: "Base parameters Θ_b: the simulated arm's true values, the estimate, its standard error" }));
  const head = el("tr");
  for (const text of ["parameter", "true", "estimated", "± std", "|error| / std"]) head.append(el("th", { scope: "col", text }));
  const thead = el("thead");
  thead.append(head);
  table.append(thead);
  const body = el("tbody");
  for (const name of result.columns) {
    const truth = trueValue(name, theta);
    const est = result.theta[name];
    const std = result.std[name];
    const row = el("tr", { "data-parameter": name });
    row.append(el("th", { scope: "row", text: readable(name) }));
    const z = truth == null || !(std > 0) ? "—" : formatNumber(Math.abs(est - truth) / std);
    for (const text of [truth == null ? "—" : Number(truth.toPrecision(4)).toString(), est.toPrecision(4), std.toPrecision(2), z]) row.append(el("td", { text }));
    body.append(row);
  }
  table.append(body);
  return table;
}

function plotSeries(samples, result, coordinates) {
  const series = [];
  coordinates.forEach((name, k) => {
    series.push({ name: `τ measured (${name})`, values: column(samples.tau, k), color: k });
    series.push({ name: `τ predicted (${name})`, values: column(result.tau_predicted, k), color: k, dash: true });
  });
  return series;
}

function summary(result) {
  return `cond(W) = ${formatNumber(result.condition_number)} · residual rms = ${formatNumber(result.residual_rms)} N·m · `
    + `σ̂ = ${formatNumber(result.sigma)} N·m · ${result.samples} samples × ${result.columns.length} parameters`;
}

/** Build the identify block into its placeholder `node`. */
export function buildIdentify(node, block) {
  node.append(el("p", { class: "kicker", text: `Identification · ${block.model}` }));
  if (block.title) node.append(el("h3", { class: "step-title", text: block.title }));
  const values = {};
  const noise = { sigma: block.noise.value };
  const arm = new Set(block.arm || []);
  const fit = new Set(block.fit || []);
  const rerun = debounce(() => run(), 250);
  const sliders = el("div", { class: "sliders" });
  for (const s of block.sliders || []) sliders.append(sliderRow(s, s.name, values, rerun).wrap);
  sliders.append(sliderRow({ name: "sigma", ...block.noise }, "σ", noise, rerun).wrap);
  node.append(sliders);
  const effects = block.effects || [];
  if (effects.length) {
    node.append(switchGroup("The simulated arm has", "arm", effects, arm, rerun));
    node.append(switchGroup("The fit models", "fit", effects, fit, rerun));
  }
  const numbers = el("p", { class: "identify-numbers", role: "status" });
  const tableBox = el("div", { class: "identify-result" });
  const chartBox = el("div", { class: "chart", role: "img", "aria-label": `Measured and predicted torques of ${block.model}` });
  const note = el("p", { class: "status", role: "status" });
  node.append(numbers, tableBox, chartBox, note);
  const chart = new Chart(chartBox, { yLabel: "τ (N·m)", height: 260 });
  let controller = null;
  let runs = 0;

  async function run() {
    if (controller) controller.abort();
    controller = new AbortController();
    const { signal } = controller;
    const mine = ++runs;
    note.textContent = "Computing…";
    note.dataset.kind = "info";
    note.hidden = false;
    node.setAttribute("aria-busy", "true");
    try {
      const friction = {};
      for (const e of effects) if (arm.has(e.name) && e.name !== "rotor") friction[e.name] = e.values;
      const rotor = effects.find((e) => e.name === "rotor" && arm.has("rotor"));
      const excite = {
        model: block.model,
        trajectory: substitute(block.trajectory, values),
        t_final: block.t_final || 20,
        dt: block.dt || 0.04,
        noise: noise.sigma,
        seed: block.seed ?? 1,
      };
      if (block.samples) excite.samples = block.samples;
      if (Object.keys(friction).length) excite.friction = friction;
      if (rotor) excite.rotor_inertia = rotor.values;
      const data = await api("/api/identify/excite", excite, { signal });
      if (mine !== runs) return;
      const request = {
        model: block.model,
        samples: data.samples,
        friction: { viscous: fit.has("viscous"), coulomb: fit.has("coulomb") },
        rotor_inertia: fit.has("rotor"),
      };
      const result = await api("/api/identify", request, { signal });
      if (mine !== runs) return;
      tableBox.replaceChildren(resultTable(result, data.theta));
      numbers.textContent = summary(result);
      chart.update(data.samples.t, plotSeries(data.samples, result, block.coordinates || []));
      node.dataset.condition = String(result.condition_number);
      node.dataset.residual = String(result.residual_rms);
      node.dataset.updated = String(mine);
      note.textContent = "";
      note.hidden = true;
    } catch (err) {
      if (err && err.name === "AbortError") return;
      tableBox.replaceChildren();
      numbers.textContent = "";
      note.textContent = describe(err);
      note.dataset.kind = "error";
      note.hidden = false;
    } finally {
      if (mine === runs) node.removeAttribute("aria-busy");
    }
  }
  whenNear(node, () => runs || run()); // the first identification when the block is about to be seen
}
