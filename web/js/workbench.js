// The workbench: a model form and its JSON kept in sync; derive, simulate and export it.

import { api, ApiError, derivationPart, derivationSteps, describe, url } from "./api.js";
import { escapeHTML, texLater } from "./math.js";
import { stepSection } from "./blocks.js";
import { Chart, PhaseChart, inverseSeries, multiplierNames, simulationSeries } from "./plot.js";
import { watchScrollables } from "./scrollable.js";
import { typesetForPrintAndLinks, typesetSoon } from "./typeset.js";

const STORE = "lagrangelab:workbench";
const $ = (id) => document.getElementById(id);
const form = $("model-form");
const jsonBox = $("json");
const FORM_FIELDS = new Set(["name", "title", "summary", "coordinates", "parameters", "bodies", "gravity", "potential", "dissipation"]);

let model = null;

// ---- state <-> storage and JSON -----------------------------------------------------------------

function save() {
  try {
    localStorage.setItem(STORE, JSON.stringify(model));
  } catch (_) {
    /* not remembered */
  }
}

function writeJSON() {
  jsonBox.value = JSON.stringify(model, null, 2);
  jsonBox.removeAttribute("aria-invalid");
  message($("json-message"), "");
}

function changed({ rebuild = false } = {}) {
  if (rebuild) renderForm();
  writeJSON();
  save();
  clearInvalid();
}

function message(node, text, kind = "info") {
  node.textContent = text;
  node.dataset.kind = kind;
}

// ---- the form -----------------------------------------------------------------------------------

function field({ label, path, value, placeholder = "", cls = "mono" }) {
  const id = `f-${path.replace(/[^A-Za-z0-9]/g, "-")}`;
  const wrap = document.createElement("div");
  wrap.className = "field";
  wrap.innerHTML = `<label for="${id}">${escapeHTML(label)}</label>`;
  const input = document.createElement("input");
  Object.assign(input, { id, type: "text", value: value ?? "", placeholder, spellcheck: false, autocomplete: "off" });
  input.className = cls;
  input.dataset.path = path;
  wrap.append(input);
  return [wrap, input];
}

function renderParameters() {
  const box = $("parameters");
  box.replaceChildren();
  const entries = Object.entries(model.parameters || {});
  entries.forEach(([name, value], i) => {
    const row = document.createElement("div");
    row.className = "param-row";
    const [nameField, nameInput] = field({ label: `Parameter ${i + 1}`, path: `parameters.${name}`, value: name });
    const [valueField, valueInput] = field({ label: "Default value", path: `parameters.${name}:value`, value: String(value) });
    valueInput.inputMode = "decimal";
    const remove = document.createElement("button");
    Object.assign(remove, { type: "button", className: "secondary small", textContent: "Remove" });
    remove.setAttribute("aria-label", `Remove parameter ${name}`);
    row.append(nameField, valueField, remove);
    box.append(row);
    const rebuild = () => {
      const out = {};
      for (const r of box.querySelectorAll(".param-row")) {
        const [n, v] = r.querySelectorAll("input");
        if (n.value.trim()) out[n.value.trim()] = Number(v.value);
      }
      model.parameters = out;
      changed();
    };
    nameInput.addEventListener("change", () => {
      nameInput.dataset.path = `parameters.${nameInput.value.trim()}`;
      valueInput.dataset.path = `parameters.${nameInput.value.trim()}:value`;
      rebuild();
    });
    valueInput.addEventListener("input", rebuild);
    remove.addEventListener("click", () => {
      delete model.parameters[nameInput.value.trim()];
      delete model.parameters[name];
      changed({ rebuild: true });
    });
  });
}

function renderBodies() {
  const box = $("bodies");
  box.replaceChildren();
  (model.bodies || []).forEach((body, i) => {
    const card = document.createElement("fieldset");
    card.className = "body-card";
    card.innerHTML = `<legend>Body ${i + 1}</legend>`;
    const remove = document.createElement("button");
    Object.assign(remove, { type: "button", className: "secondary small remove", textContent: "Remove" });
    remove.setAttribute("aria-label", `Remove body ${i + 1}`);
    remove.addEventListener("click", () => {
      model.bodies.splice(i, 1);
      changed({ rebuild: true });
    });
    card.append(remove);
    const row1 = document.createElement("div");
    row1.className = "row";
    const inputs = {};
    for (const [key, label] of [["name", "Name"], ["mass", "Mass"]]) {
      const [wrap, input] = field({ label, path: `bodies[${i}].${key}`, value: body[key] });
      inputs[key] = input;
      row1.append(wrap);
    }
    const row2 = document.createElement("div");
    row2.className = "row com";
    const com = Array.isArray(body.com) ? body.com : ["0", "0", "0"];
    ["x", "y", "z"].forEach((axis, k) => {
      const [wrap, input] = field({ label: `Centre of mass ${axis}`, path: `bodies[${i}].com[${k}]`, value: com[k] });
      input.addEventListener("input", () => {
        body.com = Array.isArray(body.com) ? body.com : ["0", "0", "0"];
        body.com[k] = input.value;
        changed();
      });
      row2.append(wrap);
    });
    card.append(row1, row2);
    if (Array.isArray(body.rotation) || Array.isArray(body.inertia)) {
      const p = document.createElement("p");
      p.className = "help muted";
      p.textContent = "This body has a 3×3 rotation or inertia: edit those in the JSON.";
      card.append(p);
    } else {
      const row3 = document.createElement("div");
      row3.className = "row";
      for (const [key, label] of [["rotation_z", "Angle about z"], ["inertia", "Inertia about the centre of mass"]]) {
        const [wrap, input] = field({ label, path: `bodies[${i}].${key}`, value: body[key], placeholder: "empty: point mass" });
        inputs[key] = input;
        row3.append(wrap);
      }
      card.append(row3);
    }
    for (const [key, input] of Object.entries(inputs)) {
      input.addEventListener("input", () => {
        if (input.value.trim() === "" && key !== "name" && key !== "mass") delete body[key];
        else body[key] = input.value;
        changed();
      });
    }
    box.append(card);
  });
}

function renderForm() {
  $("name").value = model.name || "";
  $("title").value = model.title || "";
  $("coordinates").value = (model.coordinates || []).join(", ");
  const gravity = Array.isArray(model.gravity) ? model.gravity : ["", "", ""];
  [0, 1, 2].forEach((k) => ($(`gravity-${k}`).value = gravity[k] ?? ""));
  $("potential").value = model.potential || "";
  $("dissipation").value = model.dissipation || "";
  renderParameters();
  renderBodies();
  const extra = Object.keys(model).filter((k) => !FORM_FIELDS.has(k));
  $("extra-fields").hidden = !extra.length;
  $("extra-fields").textContent = extra.length ? `Also in this model (edit in the JSON): ${extra.join(", ")}.` : "";
  const n = (model.coordinates || []).length;
  const fit = (id, fill) => {
    const values = $(id).value.split(",").filter((s) => s.trim());
    if (values.length !== n) $(id).value = Array(n).fill(fill).join(", ");
  };
  fit("q0", "0.5");
  fit("qdot0", "0");
  $("stabilization-field").hidden = !multiplierNames(model).length;
}

// The JSON editor is read 350 ms after its last keystroke; an action pressed before then reads it
// first (busy), so it runs on the model the editor shows, not the one before the last edit.
let jsonTimer = null;

/** The editor's JSON as the model (the form follows it); its error message, or "" if it was read. */
function readJSON() {
  clearTimeout(jsonTimer);
  jsonTimer = null;
  try {
    const parsed = JSON.parse(jsonBox.value);
    if (!parsed || typeof parsed !== "object" || Array.isArray(parsed)) throw new Error("The JSON must be an object: {\"coordinates\": [...], ...}.");
    model = parsed;
    jsonBox.removeAttribute("aria-invalid");
    message($("json-message"), "The form follows the JSON.", "ok");
    renderForm();
    save();
    return "";
  } catch (err) {
    jsonBox.setAttribute("aria-invalid", "true");
    message($("json-message"), `Not valid JSON yet: ${err.message}`, "error");
    return err.message;
  }
}

function bindStaticFields() {
  $("name").addEventListener("input", () => {
    model.name = $("name").value.trim();
    changed();
  });
  $("title").addEventListener("input", () => {
    model.title = $("title").value;
    changed();
  });
  $("coordinates").addEventListener("change", () => {
    model.coordinates = $("coordinates").value.split(",").map((s) => s.trim()).filter(Boolean);
    changed({ rebuild: true });
  });
  [0, 1, 2].forEach((k) =>
    $(`gravity-${k}`).addEventListener("input", () => {
      const values = [0, 1, 2].map((j) => $(`gravity-${j}`).value.trim());
      if (values.every((v) => !v)) delete model.gravity;
      else model.gravity = values.map((v) => v || "0");
      changed();
    }),
  );
  for (const key of ["potential", "dissipation"]) {
    $(key).addEventListener("input", () => {
      const v = $(key).value.trim();
      if (v) model[key] = v;
      else delete model[key];
      changed();
    });
  }
  $("add-parameter").addEventListener("click", () => {
    model.parameters = model.parameters || {};
    let k = 1;
    while (`p${k}` in model.parameters) k += 1;
    model.parameters[`p${k}`] = 1.0;
    changed({ rebuild: true });
    $("parameters").querySelector(".param-row:last-child input").focus();
  });
  $("add-body").addEventListener("click", () => {
    model.bodies = model.bodies || [];
    model.bodies.push({ name: `body${model.bodies.length + 1}`, mass: "m", com: ["0", "0", "0"] });
    changed({ rebuild: true });
    $("bodies").querySelector(".body-card:last-child input").focus();
  });
  jsonBox.addEventListener("input", () => {
    clearTimeout(jsonTimer);
    jsonTimer = setTimeout(readJSON, 350);
  });
  form.addEventListener("submit", (e) => e.preventDefault());
}

// ---- URDF import ---------------------------------------------------------------------------------

async function importURDF() {
  const file = $("urdf-file").files[0];
  const source = file ? await file.text() : $("urdf").value;
  if (!source.trim()) {
    message($("urdf-message"), "Paste a URDF or choose a file first.", "error");
    return;
  }
  message($("urdf-message"), "Importing…", "info");
  try {
    const request = { format: "urdf", source, parameters: $("urdf-parameters").value, snap: !$("urdf-literal").checked };
    if ($("urdf-no-slip").checked) request.wheels = "no_slip";  // a planar base only: else the server says so
    const out = await api("/api/models/import", request);
    model = out.model;
    changed({ rebuild: true });
    const notes = out.warnings.length ? ` Warnings: ${out.warnings.join(" ")}` : "";
    const what = out.planar_base
      ? `a planar base (${model.coordinates.join(", ")}) with ${out.planar_base.wheels.length} wheels`
      : `${model.coordinates.length} joints (${model.coordinates.join(", ")})`;
    message($("urdf-message"), `Imported ${what}.${notes}`, "ok");
  } catch (err) {
    const where = err instanceof ApiError && err.where ? ` (at ${err.where})` : "";
    message($("urdf-message"), `${describe(err)}${where}`, "error");
  }
}

// ---- presets ------------------------------------------------------------------------------------

// The form is busy while a preset loads (edits made meanwhile would be replaced), and only the
// last preset asked for is shown when several requests overlap.
let presetRequest = 0;

async function loadPreset(id) {
  const ticket = ++presetRequest;
  form.setAttribute("aria-busy", "true");
  try {
    const loaded = await api(`/api/models/${encodeURIComponent(id)}`);
    if (ticket !== presetRequest) return;
    model = loaded;
    changed({ rebuild: true });
  } finally {
    if (ticket === presetRequest) form.removeAttribute("aria-busy");
  }
}

// The list of built-ins names the one to open with (its "workbench" flag): the page names none.
async function initPresets() {
  const select = $("preset");
  let list = [];
  try {
    list = await api("/api/models");
    for (const m of list) {
      const option = document.createElement("option");
      option.value = m.id;
      option.textContent = m.title || m.id;
      select.append(option);
    }
  } catch (err) {
    message($("run-message"), describe(err), "error");
  }
  select.addEventListener("change", () => {
    if (select.value) loadPreset(select.value).catch((err) => message($("run-message"), describe(err), "error"));
  });
  const start = list.find((m) => m.workbench) || list[0];
  return start ? start.id : null;
}

// ---- errors pointing at a field ------------------------------------------------------------------

function clearInvalid() {
  for (const node of document.querySelectorAll('[aria-invalid="true"]')) {
    if (node !== jsonBox) node.removeAttribute("aria-invalid");
  }
}

function showError(err) {
  message($("run-message"), describe(err), "error");
  if (!(err instanceof ApiError) || !err.where) return;
  const path = err.where.replace(/^model\.?/, "");
  const inputs = [...document.querySelectorAll("[data-path]")]; // the model form and the run fields
  const target =
    inputs.find((i) => i.dataset.path === path) ||
    inputs.find((i) => path.startsWith(i.dataset.path + ".") || path.startsWith(i.dataset.path + "[")) ||
    inputs.find((i) => i.dataset.path.startsWith(path));
  if (target) {
    target.setAttribute("aria-invalid", "true");
    target.focus();
  }
}

// ---- actions ------------------------------------------------------------------------------------

function numbers(id, label) {
  const values = $(id).value.split(",").map((s) => s.trim()).filter(Boolean).map(Number);
  if (values.some((v) => !Number.isFinite(v))) throw new Error(`${label}: numbers separated by commas.`);
  return values;
}

async function busy(button, work) {
  const buttons = document.querySelectorAll(".actions button");
  buttons.forEach((b) => (b.disabled = true));
  clearInvalid();
  let failed = false;
  try {
    const unread = jsonTimer !== null ? readJSON() : "";
    if (unread && button.id !== "import-urdf") throw new Error(`The model JSON is not valid yet: ${unread}`);
    await work();
  } catch (err) {
    failed = true;
    showError(err);
  } finally {
    buttons.forEach((b) => (b.disabled = false));
    // keep the focus on the field an error points at; else give it back to the button
    if (!failed || !document.activeElement || document.activeElement === document.body) button.focus();
  }
}

function propertyList(props) {
  const ul = document.createElement("ul");
  ul.className = "properties";
  const items = [
    ["M symmetric", props.mass_matrix_symmetric],
    ["M positive definite", props.mass_matrix_positive_definite],
    ["Ṁ − 2C skew-symmetric", props.mdot_minus_2c_skew_symmetric],
    ["regressor reproduces the equations", props.regressor_reproduces_equations],
  ];
  for (const [label, value] of items) {
    if (value === undefined || value === null) continue;
    const li = document.createElement("li");
    li.dataset.ok = String(value === true);
    li.textContent = `${label}: ${value === true ? "yes" : value === false ? "no" : value}`;
    ul.append(li);
  }
  return ul;
}

// Each step is shown as soon as the server has it (the derivation streamed); the heading and the
// properties once it is done. The previous derivation stays until the first new step arrives,
// and comes back if this one fails. A step's math is typeset as on a lesson page: what is within
// half a screen before the next frame (the steps that arrive together, in one go), the rest of
// the next screen in idle time, between the steps that arrive, and the rest as it comes near
// (typeset.js); typesetting all 18 steps of a derivation at once, and laying them out, cost the
// page several times the derivation of a small model.
async function derive() {
  message($("run-message"), "Deriving… (a large model can take a few seconds)", "info");
  const start = performance.now();
  const box = $("derivation");
  const previous = [...box.childNodes];
  const h = document.createElement("h3");
  h.textContent = `Derivation of ${model.title || model.name || "the model"}`;
  let shown = 0;
  let d;
  try {
    const posted = JSON.parse(JSON.stringify(model));
    const part = (path) => derivationPart(posted, path); // a part the outline deferred, when opened
    d = await derivationSteps(posted, (step) => {
      if (shown === 0) box.replaceChildren(h);
      const section = stepSection(step, { heading: "h4", part, tex: texLater });
      box.append(section);
      typesetSoon(section);
      shown += 1;
      if (step.total) message($("run-message"), `Deriving… ${shown} of ${step.total} steps`, "info");
    }, { detail: "outline" });
  } catch (err) {
    box.replaceChildren(...previous);
    throw err;
  }
  if (shown === 0) box.replaceChildren(h);
  h.textContent = `Derivation of ${d.title || d.model || "the model"}`;
  h.after(propertyList(d.properties || {}));
  message($("run-message"), `Derived in ${((performance.now() - start) / 1000).toFixed(1)} s: ${d.steps.length} steps.`, "ok");
}

let charts = null;
async function simulate() {
  const n = (model.coordinates || []).length;
  const q0 = numbers("q0", "Initial q");
  const qdot0 = numbers("qdot0", "Initial q̇");
  if (q0.length !== n || qdot0.length !== n) throw new Error(`Give ${n} initial values for q and for q̇ (one per coordinate).`);
  const request = {
    model,
    q0,
    qdot0,
    t_final: Number($("t-final").value),
    dt: Number($("dt").value),
    integrator: $("integrator").value,
    samples: 800,
  };
  const inputs = $("inputs").value.split(";").map((s) => s.trim()).filter(Boolean);
  if (inputs.length) request.inputs = inputs;
  const constraints = multiplierNames(model);
  const omega = Number($("stabilization").value);
  if (constraints.length && omega > 0) request.stabilization = omega;
  message($("run-message"), "Simulating…", "info");
  forget();
  const result = await api("/api/simulate", request);
  $("simulation").hidden = false;
  charts = charts || {
    q: new Chart($("chart-q")),
    energy: new Chart($("chart-energy"), { yLabel: "energy" }),
    phase: new PhaseChart($("chart-phase"), { xLabel: "q", yLabel: "q_dot", height: 300 }),
    lambda: new Chart($("chart-lambda"), { yLabel: "λ" }),
    residual: new Chart($("chart-residual"), { yLabel: "h(q)" }),
  };
  const named = simulationSeries(result, model.coordinates, constraints);
  charts.q.update(result.t, model.coordinates.map((name) => ({ name, values: named[name] })));
  if (named.energy) charts.energy.update(result.t, [{ name: "energy", values: named.energy }]);
  charts.phase.update(model.coordinates.map((name) => ({ name, x: named[name], y: named[`${name}_dot`] })));
  let note = "";
  const hasConstraints = Boolean(result.multipliers && constraints.length);
  $("constraint-charts").hidden = !hasConstraints;
  if (hasConstraints) {
    charts.lambda.update(result.t, constraints.map((name) => ({ name, values: named[name] })));
    const residuals = constraints.map((name, k) => ({ name: `residual_${k + 1} (${name})`, values: named[`residual_${k + 1}`] }));
    charts.residual.update(result.t, residuals);
    const worst = Math.max(...residuals.flatMap((r) => r.values.map((v) => Math.abs(v))));
    note = `; largest constraint drift ${worst.toExponential(2)}`;
  }
  const e = named.energy || [];
  const drift = e.length ? Math.max(...e.map((v) => Math.abs(v - e[0]))) : NaN;
  remember("/api/simulate", request, "simulation");
  message($("run-message"), `Simulated ${result.t.length} samples${Number.isFinite(drift) ? `; largest energy change ${drift.toExponential(2)}` : ""}${note}.`, "ok");
}

/** "m = 1.5, l = 0.9" → {m: 1.5, l: 0.9} (empty: null). */
function assignments(id, label) {
  const text = $(id).value.trim();
  if (!text) return null;
  const out = {};
  for (const part of text.split(",").map((s) => s.trim()).filter(Boolean)) {
    const m = /^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(\S+)$/.exec(part);
    if (!m || !Number.isFinite(Number(m[2]))) throw new Error(`${label}: name = number, separated by commas (got "${part}").`);
    out[m[1]] = Number(m[2]);
  }
  return out;
}

// the last run that succeeded, for "Download CSV" (the same request with format csv)
let lastRun = null;
function remember(path, request, what) {
  lastRun = { path, request: JSON.parse(JSON.stringify(request)), what };
  $("export-csv").hidden = false;
  $("export-csv").textContent = `Download CSV (${what})`;
}

function forget() {
  lastRun = null;
  $("export-csv").hidden = true;
}

async function downloadCSV() {
  if (!lastRun) throw new Error("Run a simulation or inverse dynamics first: the CSV holds its samples.");
  await download(lastRun.path, "run.csv", { ...lastRun.request, format: "csv" });
}

let inverseCharts = null;
async function inverse() {
  const n = (model.coordinates || []).length;
  const trajectory = $("trajectory").value.split(";").map((s) => s.trim()).filter(Boolean);
  $("inverse-options").open = true;
  if (trajectory.length !== n) {
    $("trajectory").setAttribute("aria-invalid", "true");
    $("trajectory").focus();
    throw new Error(`Give the desired motion as ${n} expression${n === 1 ? "" : "s"} of t (${model.coordinates.join(", ")}), separated by semicolons.`);
  }
  const request = {
    model,
    trajectory,
    t_final: Number($("t-final").value),
    dt: Number($("dt").value),
    integrator: $("integrator").value === "dop853" ? "dop853" : "rk4",
    samples: 800,
    round_trip: true,
  };
  const plant = assignments("plant-params", "Robot's parameters");
  if (plant) request.plant_params = plant;
  if ($("gains").value.trim()) {
    const gains = numbers("gains", "Feedback gains");
    if (gains.length !== 2) throw new Error("Feedback gains: two numbers, k_p and k_d.");
    request.feedback = gains;
  }
  message($("run-message"), "Computing the torques and replaying them…", "info");
  forget();
  const result = await api("/api/inverse-dynamics", request);
  remember("/api/inverse-dynamics", request, "inverse dynamics");
  $("inverse-results").hidden = false;
  inverseCharts = inverseCharts || { q: new Chart($("chart-tracking")), tau: new Chart($("chart-tau"), { yLabel: "τ" }) };
  const view = inverseSeries(result, model.coordinates, { feedback: Boolean(request.feedback), sent: Boolean(request.feedback || plant) });
  inverseCharts.q.update(result.t, view.motion);
  $("tau-title").textContent = view.body ? "Wrench at B, body frame" : "Torques";
  inverseCharts.tau.yLabel = view.forceLabel;
  inverseCharts.tau.update(result.t, view.forces);
  message($("run-message"), `Inverse dynamics: ${result.t.length} samples; largest tracking error of the replay |q − q*| = ${result.round_trip.max_error.toExponential(2)}.`, "ok");
}

async function openScene() {
  // the scene server validates and derives the model; the page opens in a tab of its own
  const scene = await api("/api/scenes", { model: JSON.parse(JSON.stringify(model)) });
  const box = $("run-message");
  const link = document.createElement("a");
  link.href = url(scene.url);
  link.target = "_blank";
  link.rel = "noopener";
  link.id = "scene-link";
  link.textContent = "open the 3D scene";
  box.replaceChildren("The 3D scene of this model is ready: ", link, " (a new tab; joint sliders and motion from the simulation).");
  box.dataset.kind = "ok";
}

async function download(path, fallbackName, body = { model }) {
  const response = await api(path, body, { raw: true });
  const blob = await response.blob();
  const disposition = response.headers.get("Content-Disposition") || "";
  const name = (/filename="([^"]+)"/.exec(disposition) || [])[1] || fallbackName;
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = name;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
  message($("run-message"), `Downloaded ${name}.`, "ok");
}

// ---- start --------------------------------------------------------------------------------------

async function start() {
  bindStaticFields();
  const actions = {
    derive: derive,
    simulate: simulate,
    inverse: inverse,
    scene: openScene,
    "export-latex": () => download("/api/export/latex", "model.tex"),
    "export-python": () => download("/api/export/python", "model_dynamics.py"),
    "export-csv": downloadCSV,
    "import-urdf": importURDF,
  };
  for (const [id, work] of Object.entries(actions)) {
    $(id).addEventListener("click", () => busy($(id), work));
  }
  const presets = initPresets();
  watchScrollables();
  typesetForPrintAndLinks(); // a printed derivation is typeset in full
  try {
    model = JSON.parse(localStorage.getItem(STORE) || "null");
  } catch (_) {
    model = null;
  }
  if (model && typeof model === "object") changed({ rebuild: true });
  else {
    const start = await presets;
    if (start) await loadPreset(start).catch((err) => message($("run-message"), describe(err), "error"));
  }
  document.documentElement.dataset.ready = "1";
}

start();
