// The plot block of a lesson page: parameter sliders over a chart of a simulation, the energy, an
// evaluation swept over a coordinate, a phase portrait or an inverse-dynamics replay.

import { api, describe, modelInfo } from "./api.js";
import { buildControlPlot } from "./control_plot.js";
import { Chart, PhaseChart, checksum, column, debounce, evaluateValue, formatNumber, inverseSeries, linspace, multiplierNames, simulationSeries } from "./plot.js";
import { el, kicker, status } from "./dom.js";
import { sliderRow } from "./slider.js";
import { whenNear } from "./typeset.js";

export function buildPlot(node, block) {
  const kind = block.plot_kind || "simulate";
  if (kind === "control") return buildControlPlot(node, block);
  const label = { simulate: "Simulation", energy: "Energy", evaluate: "Evaluation", phase: "Phase portrait", inverse: "Inverse dynamics" }[kind] || "Plot";
  node.append(kicker(`${label} · ${block.model}`));
  if (block.title) node.append(el("h3", { class: "step-title", text: block.title }));
  const sliders = el("div", { class: "sliders" });
  const values = {}; // parameter values (of the plant, for an inverse plot)
  const gains = {}; // an inverse plot's feedback gains kp, kd
  const inputs = [];
  const slider = (s, into, text) => {
    const { wrap, input } = sliderRow(s, text, into, () => rerun());
    sliders.append(wrap);
    inputs.push(input);
  };
  const robotSliders = kind === "inverse" && block.vary !== "model";
  for (const s of block.sliders || []) slider(s, values, robotSliders ? `${s.name} (robot)` : s.name);
  for (const s of block.gains || []) slider(s, gains, `${s.name} (gain)`);
  if (inputs.length) node.append(sliders);
  const chartBox = el("div", { class: "chart", role: "img", "aria-label": `${label} of ${block.model}` });
  const note = el("p", { class: "status", role: "status" });
  node.append(chartBox);
  let torqueChart = null;
  if (kind === "inverse") {
    const torqueBox = el("div", { class: "chart", role: "img", "aria-label": `Torques sent to ${block.model}` });
    node.append(torqueBox);
    torqueChart = new Chart(torqueBox, { yLabel: "τ sent", height: 230 });
  }
  node.append(note);
  const chart =
    kind === "phase"
      ? new PhaseChart(chartBox, { xLabel: block.coordinate || "q", yLabel: `${block.coordinate || "q"}_dot` })
      : new Chart(chartBox, {
          xLabel: kind === "evaluate" ? block.sweep || "q" : "t (s)",
          yLabel: kind === "energy" ? "energy" : "",
        });
  let controller = null;
  let runs = 0;

  async function run() {
    if (controller) controller.abort();
    controller = new AbortController();
    const signal = controller.signal;
    const run = ++runs;
    status(note, "Computing…");
    node.setAttribute("aria-busy", "true");
    try {
      const info = await modelInfo(block.model);
      const n = info.coordinates.length;
      const q0 = block.q0 || Array(n).fill(0);
      const qdot0 = block.qdot0 || Array(n).fill(0);
      let x;
      let series;
      if (kind === "evaluate") {
        const k = Math.max(0, info.coordinates.indexOf(block.sweep));
        const [a, b] = block.range || [-Math.PI, Math.PI];
        x = linspace(a, b, block.points || 41);
        const answers = await Promise.all(
          x.map((v) => {
            const q = q0.slice();
            q[k] = v;
            return api("/api/evaluate", { model: block.model, params: values, q, qdot: qdot0 }, { signal });
          }),
        );
        const names = block.series || ["M_11"];
        series = names.map((name) => ({ name, values: answers.map((r) => evaluateValue(r, name)) }));
      } else if (kind === "inverse") {
        // feed-forward torques along the trajectory (the model's own parameter values), sent
        // to a robot whose parameters are the sliders, with the PD gains of the sliders on top
        const request = {
          model: block.model,
          trajectory: block.trajectory,
          t_final: block.t_final || 5,
          dt: block.dt || 0.01,
          integrator: block.integrator || "rk4",
          samples: 600,
          round_trip: true,
        };
        if (robotSliders) request.plant_params = values;
        else request.params = values;
        if (block.gains) request.feedback = [gains.kp || 0, gains.kd || 0];
        const result = await api("/api/inverse-dynamics", request, { signal });
        if (run !== runs) return;
        x = result.t;
        const view = inverseSeries(result, info.coordinates, { feedback: Boolean(block.gains), sent: Boolean(block.gains) || robotSliders });
        series = view.motion;
        torqueChart.yLabel = view.forceLabel;
        torqueChart.update(x, view.forces);
        node.dataset.maxError = String(result.round_trip.max_error);
        chart.update(x, series);
        node.dataset.updated = String(run);
        node.dataset.checksum = checksum(series.map((s) => s.values));
        status(note, `Largest tracking error |q − q*|: ${formatNumber(result.round_trip.max_error)}.`);
        return;
      } else if (kind === "phase") {
        // one batch request: every initial state of q0 (qdot0: one state for all, or one each)
        const k = Math.max(0, info.coordinates.indexOf(block.coordinate || info.coordinates[0]));
        const name = info.coordinates[k];
        const states = Array.isArray(q0[0]) ? q0 : [q0];
        const request = {
          model: block.model,
          params: values,
          q0: states,
          qdot0,
          t_final: block.t_final || 5,
          dt: block.dt || 0.01,
          integrator: block.integrator || "rk4",
          samples: 400,
        };
        const result = await api("/api/simulate", request, { signal });
        const curves = result.q.map((traj, b) => ({
          name: `${name}(0) = ${formatNumber(states[b][k])}`,
          x: column(traj, k),
          y: column(result.qdot[b], k),
        }));
        if (run !== runs) return;
        chart.update(curves);
        node.dataset.updated = String(run);
        node.dataset.curves = String(curves.length);
        node.dataset.checksum = checksum(curves.map((c) => c.y));
        status(note, "");
        return;
      } else {
        const request = {
          model: block.model,
          params: values,
          t_final: block.t_final || 5,
          dt: block.dt || 0.01,
          integrator: block.integrator || "rk4",
          samples: 600,
        };
        if (block.nu0 || block.pose0) {
          request.nu0 = block.nu0 || [0, 0, 0];
          request.pose0 = block.pose0 || [0, 0, 0];
        } else {
          request.q0 = q0;
          request.qdot0 = qdot0;
        }
        if (block.inputs) request.inputs = block.inputs;
        if (block.stabilization) request.stabilization = block.stabilization;
        if (block.quantities) request.quantities = block.quantities;
        const result = await api("/api/simulate", request, { signal });
        const named = simulationSeries(result, info.coordinates, multiplierNames(info));
        const wanted = block.series || (kind === "energy" ? ["energy"] : result.pose ? ["X", "Y", "psi"] : info.coordinates);
        const unknown = wanted.filter((name) => !(name in named));
        if (unknown.length) throw new Error(`No series ${unknown.join(", ")}; there are ${Object.keys(named).join(", ")}.`);
        x = result.t;
        const labels = block.labels || {};
        const dashed = block.dashed || [];
        series = wanted.map((name) => ({ name: labels[name] || name, values: named[name], dash: dashed.includes(name) }));
      }
      if (run !== runs) return;
      chart.update(x, series);
      node.dataset.updated = String(run);
      // a fingerprint of the plotted numbers (tests and curious readers can see it change)
      node.dataset.checksum = checksum(series.map((s) => s.values));
      status(note, "");
    } catch (err) {
      if (err && err.name === "AbortError") return;
      status(note, describe(err), "error");
    } finally {
      if (run === runs) node.removeAttribute("aria-busy");
    }
  }
  const rerun = debounce(run, 250);
  whenNear(node, () => runs || run()); // the first simulation when the plot is about to be seen
}

