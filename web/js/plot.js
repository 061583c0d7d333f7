// Charts (uPlot, window.uPlot) of simulations and of evaluated quantities.

const COLORS = ["#1d4e89", "#c0392b", "#2e7d32", "#8e44ad", "#d35400", "#00838f", "#6d4c41", "#37474f"];

/** The decimals a tick step needs: the fewest d with step·10^d a whole number (0 to 12). */
export function tickDecimals(step) {
  for (let d = 0; d <= 12; d++) {
    const scaled = Math.abs(step) * 10 ** d;
    if (Math.abs(scaled - Math.round(scaled)) < 1e-6 * Math.max(1, scaled)) return d;
  }
  return 12;
}

/** uPlot's axis labels with as many decimals as the tick step needs, so that a narrow range
 * (an energy constant to 1e-4 around 11.947) gets distinct labels (uPlot's default keeps three
 * decimals and repeats them); far from 1 they switch to powers of ten. */
export function tickLabels(u, splits, axisIdx, space, step) {
  const d = tickDecimals(step);
  const big = splits.reduce((m, v) => (v == null ? m : Math.max(m, Math.abs(v))), 0);
  const scientific = big >= 1e6 || d > 6;
  return splits.map((v) => (v == null ? "" : scientific ? Number(Number(v).toPrecision(4)).toExponential() : Number(v).toFixed(d)));
}

/** The width of the y axis' tick labels: 60 px, or more for long labels (7.5 px a character),
 * so that the axis title never sits on them. */
export function tickSpace(u, values) {
  const longest = (values || []).reduce((m, v) => Math.max(m, String(v ?? "").length), 0);
  return Math.max(60, Math.ceil(20 + 7.5 * longest));
}

/** A uPlot chart in a container: follows the container's width, rebuilt when its series change. */
class BaseChart {
  constructor(container, { xLabel, yLabel, height }) {
    this.container = container;
    this.xLabel = xLabel;
    this.yLabel = yLabel;
    this.height = height;
    this.plot = null;
    this.names = null;
    if (window.ResizeObserver) {
      this.observer = new ResizeObserver(() => this.resize());
      this.observer.observe(container);
    }
  }

  width() {
    return Math.max(240, Math.floor(this.container.clientWidth || 600));
  }

  resize() {
    if (this.plot) this.plot.setSize({ width: this.width(), height: this.height });
  }

  axes() {
    return [
      { label: this.xLabel, stroke: "#3d4852", grid: { stroke: "#e6e3dc" }, values: tickLabels },
      { label: this.yLabel, stroke: "#3d4852", grid: { stroke: "#e6e3dc" }, size: tickSpace, values: tickLabels },
    ];
  }

  /** New data for the same series names, or a new chart from options(names) for others. */
  draw(names, data, options) {
    if (this.plot && this.names && this.names.join() === names.join()) {
      this.plot.setData(data);
      return;
    }
    if (this.plot) this.plot.destroy();
    this.names = names;
    this.plot = new window.uPlot({ width: this.width(), height: this.height, ...options() }, data, this.container);
  }

  destroy() {
    if (this.observer) this.observer.disconnect();
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}

/** Series against a shared x (time, or a swept coordinate). */
export class Chart extends BaseChart {
  constructor(container, { xLabel = "t (s)", yLabel = "", height = 260 } = {}) {
    super(container, { xLabel, yLabel, height });
  }

  /** x: numbers; series: [{name, values, dash?, color?}] (same length as x); a dashed series
   * (a target, a reference) may share the colour index of the solid one it is compared with. */
  update(x, series) {
    const names = series.map((s) => s.name + (s.dash ? "~" : ""));
    this.draw(names, [x, ...series.map((s) => s.values)], () => ({
      scales: { x: { time: false } },
      legend: { live: true },
      cursor: { drag: { x: false, y: false } },
      axes: this.axes(),
      series: [
        { label: this.xLabel, value: (u, v) => (v == null ? "—" : v.toFixed(3)) },
        ...series.map((s, i) => ({
          label: s.name,
          stroke: COLORS[(s.color ?? i) % COLORS.length],
          width: s.dash ? 1.5 : 2,
          ...(s.dash ? { dash: [6, 4] } : {}),
          value: (u, v) => (v == null ? "—" : Number(v).toPrecision(4)),
        })),
      ],
    }));
  }
}

/** Curves in a plane (uPlot's mode 2: each series has its own x values), e.g. phase portraits. */
export class PhaseChart extends BaseChart {
  constructor(container, { xLabel = "q", yLabel = "q_dot", height = 320 } = {}) {
    super(container, { xLabel, yLabel, height });
  }

  /** curves: [{name, x, y}] (each x and y of the same length). */
  update(curves) {
    const names = curves.map((c) => c.name);
    this.draw(names, [null, ...curves.map((c) => [c.x, c.y])], () => ({
      mode: 2,
      scales: { x: { time: false, auto: true }, y: { auto: true } },
      legend: { live: false },
      cursor: { show: false },
      axes: this.axes(),
      series: [
        {},
        ...names.map((name, i) => ({
          label: name,
          stroke: COLORS[i % COLORS.length],
          width: 1.5,
          points: { show: false },
          facets: [
            { scale: "x", auto: true },
            { scale: "y", auto: true },
          ],
        })),
      ],
    }));
  }
}

/** Column k of rows (a row that is a number stands for itself). */
/** A fingerprint of plotted numbers: each series' sum to 8 digits, comma-separated (the plots'
 * `data-checksum`: tests and curious readers can see a plot change). */
export function checksum(seriesValues) {
  return seriesValues.map((values) => values.reduce((a, v) => a + (Number(v) || 0), 0).toPrecision(8)).join(",");
}

export function column(rows, k) {
  return rows.map((row) => (Array.isArray(row) ? row[k] : row));
}

/** Series of a POST /api/inverse-dynamics answer with a round trip: the wanted motion (dashed)
 * against the replayed one, and the torques sent, with the feed-forward dashed beside them when
 * `feedback` was added (`sent`: label them as sent to a robot). The mobile robot's answer is
 * shown in its body frame: u, v, r and the wrench F_x, F_y, M_z at B. */
export function inverseSeries(result, coordinates, { feedback = false, sent = feedback } = {}) {
  const rt = result.round_trip;
  const body = Boolean(result.wrench);
  const motion = body ? ["u", "v", "r"] : coordinates;
  const forces = body ? ["F_x", "F_y", "M_z"] : coordinates.map((c) => `τ ${c}`);
  const starred = (name) => (body ? `${name}*` : name.replace("τ ", "τ* "));
  const [wanted, replayed] = body ? [result.nu, rt.nu] : [result.q, rt.q];
  const [ff, applied] = body ? [result.wrench, rt.wrench] : [result.tau, rt.tau];
  return {
    body,
    forceLabel: body ? "force (N), moment (N·m)" : sent ? "τ sent" : "τ",
    motion: motion.flatMap((c, k) => [
      { name: `${c}* (wanted)`, values: column(wanted, k), dash: true, color: k },
      { name: `${c} (robot)`, values: column(replayed, k), color: k },
    ]),
    forces: forces.flatMap((c, k) => [
      ...(feedback ? [{ name: `${starred(c)} (feed-forward)`, values: column(ff, k), dash: true, color: k }] : []),
      { name: sent ? `${c} (sent)` : c, values: column(applied, k), color: k },
    ]),
  };
}

/** The names of a model's multipliers, one per constraint (as the simulation returns them). */
export function multiplierNames(model) {
  return ((model && model.constraints) || []).map((c, k) => (c && c.name) || `lam${k + 1}`);
}

/** Named time series of a POST /api/simulate answer (multipliers: the constraints' names). */
export function simulationSeries(result, coordinates, multipliers = []) {
  const out = {};
  coordinates.forEach((name, k) => {
    if (result.q) out[name] = column(result.q, k);
    if (result.qdot) out[`${name}_dot`] = column(result.qdot, k);
  });
  if (result.energy) out.energy = result.energy;
  for (const [name, values] of Object.entries(result.quantities || {})) out[name] = values;
  if (result.multipliers && result.multipliers.length) {
    result.multipliers[0].forEach((_, k) => (out[multipliers[k] || `lam${k + 1}`] = column(result.multipliers, k)));
  }
  for (const [key, prefix] of [
    ["constraint_residual", "residual_"],
    ["constraint_rate_residual", "rate_residual_"],
  ]) {
    if (result[key] && result[key].length) result[key][0].forEach((_, k) => (out[`${prefix}${k + 1}`] = column(result[key], k)));
  }
  for (const [key, names] of [
    ["pose", ["X", "Y", "psi"]],
    ["nu", ["u", "v", "r"]],
  ]) {
    if (result[key]) names.forEach((name, k) => (out[name] = column(result[key], k)));
  }
  return out;
}

/** The value named `name` (M_12, C_21, g_1, kinetic_energy, potential_energy) of an evaluate answer. */
export function evaluateValue(result, name) {
  const m = /^([MC])_?(\d)(\d)$/.exec(name) || /^([MC])_?(\d+),(\d+)$/.exec(name);
  if (m) return result[m[1]][Number(m[2]) - 1][Number(m[3]) - 1];
  const g = /^g_?(\d+)$/.exec(name);
  if (g) return result.g[Number(g[1]) - 1];
  if (name === "T" || name === "kinetic_energy") return result.kinetic_energy;
  if (name === "V" || name === "potential_energy") return result.potential_energy;
  throw new Error(`Unknown series '${name}': use M_ij, C_ij, g_k, kinetic_energy or potential_energy.`);
}

/** Evenly spaced samples from a to b (points of them). */
export function linspace(a, b, points) {
  const n = Math.max(2, points | 0);
  return Array.from({ length: n }, (_, i) => a + ((b - a) * i) / (n - 1));
}

/** A debounced version of fn (waits `ms` after the last call). */
export function debounce(fn, ms = 250) {
  let timer = null;
  return (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => fn(...args), ms);
  };
}

/** Number formatting for slider readouts. */
export function formatNumber(value) {
  const v = Number(value);
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 100 || a < 0.01 ? v.toPrecision(3) : String(Number(v.toPrecision(3)));
}
