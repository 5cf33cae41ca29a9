// WristPilot console, study results: small inline SVG plots drawn by hand (no library).
// pairedPlot: one line per participant from interface A's value to interface B's (the
// line takes the colour of the faster interface), with the means as a dashed line.
// boxPlot: per group a Tukey box plot (quartiles, median, whiskers to the furthest
// point within 1.5 IQR, outliers) over the individual values. Both return an <svg>
// element sized by its viewBox, so it scales with its container. Text goes in as text
// nodes only (dom.js's svg(), here `s`).

import { svg as s } from './dom.js';
import { num } from './format.js';

const W = 440;
const H = 280;
const PAD = { left: 52, right: 16, top: 16, bottom: 40 };

/** Colours of the study's interfaces, in study order (A, B, then the rest). */
export const SERIES_COLOURS = ['#38bdf8', '#fb923c', '#a78bfa', '#4ade80', '#f472b6', '#facc15'];

/** The q-quantile of ascending `sorted` values, linear between order statistics. */
export function quantile(sorted, q) {
  if (!sorted.length) return NaN;
  const pos = (sorted.length - 1) * q;
  const lo = Math.floor(pos);
  const hi = Math.ceil(pos);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo);
}

/** Round axis limits and ticks (1, 2, 2.5 or 5 x 10^k apart) covering [lo, hi]. */
export function niceTicks(lo, hi, count = 5) {
  if (!Number.isFinite(lo) || !Number.isFinite(hi)) return { min: 0, max: 1, ticks: [0, 1] };
  if (lo === hi) { lo -= lo ? Math.abs(lo) * 0.1 : 1; hi += hi ? Math.abs(hi) * 0.1 : 1; }
  const raw = (hi - lo) / Math.max(1, count);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((st) => st >= raw) || 10 * mag;
  const min = Math.floor(lo / step) * step;
  const max = Math.ceil(hi / step) * step;
  const ticks = [];
  for (let v = min; v <= max + step / 2; v += step) ticks.push(Number(v.toPrecision(12)));
  return { min, max, ticks };
}

function frame(label, summary) {
  return s('svg', { viewBox: `0 0 ${W} ${H}`, class: 'plot', role: 'img', 'aria-label': summary,
    preserveAspectRatio: 'xMidYMid meet' }, s('title', {}, label));
}

function yAxis(svg, scale, unit) {
  const { ticks, y } = scale;
  const g = s('g', { class: 'plot-axis' });
  for (const v of ticks) {
    const yy = y(v);
    g.append(s('line', { x1: PAD.left, x2: W - PAD.right, y1: yy, y2: yy, class: 'plot-grid' }),
      s('text', { x: PAD.left - 6, y: yy + 4, 'text-anchor': 'end' }, formatTick(v)));
  }
  g.append(s('text', { x: 12, y: PAD.top + (H - PAD.top - PAD.bottom) / 2, 'text-anchor': 'middle',
    transform: `rotate(-90 12 ${PAD.top + (H - PAD.top - PAD.bottom) / 2})`, class: 'plot-unit' }, unit));
  svg.append(g);
}

function formatTick(v) {
  return Math.abs(v) >= 100 || Number.isInteger(v) ? String(Math.round(v)) : v.toFixed(1);
}

function yScale(values, count = 5, fixed = null) {
  const lo = fixed ? fixed[0] : Math.min(...values);
  const hi = fixed ? fixed[1] : Math.max(...values);
  const { min, max, ticks } = fixed ? { min: lo, max: hi, ticks: niceTicks(lo, hi, count).ticks } : niceTicks(lo, hi, count);
  const top = PAD.top;
  const bottom = H - PAD.bottom;
  return { min, max, ticks, y: (v) => bottom - ((v - min) / (max - min || 1)) * (bottom - top) };
}

function empty(svg, text) {
  svg.append(s('text', { x: W / 2, y: H / 2, 'text-anchor': 'middle', class: 'plot-empty' }, text));
  return svg;
}

const LABEL_GAP = 11; // px between the baselines of two participant labels

/**
 * Label positions (same order as ys) moved apart by at least `gap`, as little as they
 * can, and kept within [top, bottom] where there is room.
 */
export function spreadLabels(ys, gap, top, bottom) {
  const order = ys.map((y, i) => i).sort((i, j) => ys[i] - ys[j]);
  const out = ys.slice();
  let previous = -Infinity;
  for (const i of order) {
    out[i] = Math.max(ys[i], previous + gap);
    previous = out[i];
  }
  // Pushed past the bottom: shift the stack up, never above the top.
  let next = Infinity;
  for (const i of order.slice().reverse()) {
    out[i] = Math.max(top, Math.min(out[i], bottom, next - gap));
    next = out[i];
  }
  return out;
}

/**
 * Paired values of two interfaces, one line per participant.
 * @param {{labels: [string, string], pairs: {label: string, a: number, b: number}[], unit: string,
 *          colours?: [string, string], title?: string}} spec
 */
export function pairedPlot({ labels, pairs, unit, colours = SERIES_COLOURS, title = 'Paired values' }) {
  const [nameA, nameB] = labels;
  const svg = frame(title, `${title}: ${pairs.length} participants, ${nameA} and ${nameB}`);
  svg.classList.add('plot-paired');
  if (!pairs.length) return empty(svg, 'no participant with both interfaces yet');
  const scale = yScale(pairs.flatMap((p) => [p.a, p.b]));
  yAxis(svg, scale, unit);
  const xa = PAD.left + (W - PAD.left - PAD.right) * 0.28;
  const xb = PAD.left + (W - PAD.left - PAD.right) * 0.72;
  const lines = s('g', { class: 'plot-pairs' });
  const labelY = spreadLabels(pairs.map((p) => scale.y(p.b) + 4), LABEL_GAP, PAD.top, H - PAD.bottom);
  for (const [i, p] of pairs.entries()) {
    const colour = p.a < p.b ? colours[0] : p.b < p.a ? colours[1] : '#94a3b8';
    const ya = scale.y(p.a);
    const yb = scale.y(p.b);
    lines.append(s('g', { class: 'plot-pair', 'data-participant': p.label },
      s('title', {}, `${p.label}: ${nameA} ${num(p.a, 1)} ${unit}, ${nameB} ${num(p.b, 1)} ${unit}`),
      s('line', { x1: xa, y1: ya, x2: xb, y2: yb, stroke: colour, 'stroke-width': 2, 'stroke-opacity': 0.85 }),
      s('circle', { cx: xa, cy: ya, r: 4, fill: colours[0] }),
      s('circle', { cx: xb, cy: yb, r: 4, fill: colours[1] }),
      pairs.length <= 16 ? s('text', { x: xb + 8, y: labelY[i], class: 'plot-label' }, p.label) : null));
  }
  svg.append(lines);
  const meanA = pairs.reduce((t, p) => t + p.a, 0) / pairs.length;
  const meanB = pairs.reduce((t, p) => t + p.b, 0) / pairs.length;
  svg.append(s('g', { class: 'plot-mean' },
    s('title', {}, `mean: ${nameA} ${num(meanA, 1)} ${unit}, ${nameB} ${num(meanB, 1)} ${unit}`),
    s('line', { x1: xa - 18, y1: scale.y(meanA), x2: xa + 18, y2: scale.y(meanA) }),
    s('line', { x1: xb - 18, y1: scale.y(meanB), x2: xb + 18, y2: scale.y(meanB) }),
    s('line', { x1: xa, y1: scale.y(meanA), x2: xb, y2: scale.y(meanB), 'stroke-dasharray': '6 4' })));
  svg.append(s('g', { class: 'plot-axis' },
    s('text', { x: xa, y: H - PAD.bottom + 18, 'text-anchor': 'middle', fill: colours[0] }, nameA),
    s('text', { x: xb, y: H - PAD.bottom + 18, 'text-anchor': 'middle', fill: colours[1] }, nameB),
    s('text', { x: (xa + xb) / 2, y: H - 6, 'text-anchor': 'middle', class: 'plot-note' },
      'line colour: the faster interface · dashed: means')));
  return svg;
}

/**
 * Box plots of groups of values side by side.
 * @param {{groups: {label: string, values: number[], colour?: string}[], unit: string,
 *          domain?: [number, number], title?: string}} spec
 */
export function boxPlot({ groups, unit, domain = null, title = 'Box plot' }) {
  const all = groups.flatMap((g) => g.values);
  const svg = frame(title, `${title}: ${groups.map((g) => `${g.label} n=${g.values.length}`).join(', ')}`);
  svg.classList.add('plot-box');
  if (!all.length) return empty(svg, 'no values yet');
  const scale = yScale(all, 5, domain);
  yAxis(svg, scale, unit);
  const slot = (W - PAD.left - PAD.right) / groups.length;
  const boxW = Math.min(64, slot * 0.45);
  groups.forEach((group, i) => {
    const colour = group.colour || SERIES_COLOURS[i % SERIES_COLOURS.length];
    const cx = PAD.left + slot * (i + 0.5);
    const g = s('g', { class: 'plot-group', 'data-group': group.label });
    const values = [...group.values].sort((a, b) => a - b);
    g.append(s('text', { x: cx, y: H - PAD.bottom + 18, 'text-anchor': 'middle', class: 'plot-axis-label', fill: colour },
      `${group.label} (n=${values.length})`));
    if (values.length) {
      const q1 = quantile(values, 0.25);
      const med = quantile(values, 0.5);
      const q3 = quantile(values, 0.75);
      const iqr = q3 - q1;
      const inside = values.filter((v) => v >= q1 - 1.5 * iqr && v <= q3 + 1.5 * iqr);
      const lo = inside.length ? inside[0] : q1;
      const hi = inside.length ? inside[inside.length - 1] : q3;
      g.append(
        s('title', {}, `${group.label}: median ${num(med, 1)}, quartiles ${num(q1, 1)}–${num(q3, 1)}, ` +
          `range ${num(values[0], 1)}–${num(values[values.length - 1], 1)} ${unit}`),
        s('line', { x1: cx, x2: cx, y1: scale.y(hi), y2: scale.y(q3), class: 'plot-whisker' }),
        s('line', { x1: cx, x2: cx, y1: scale.y(q1), y2: scale.y(lo), class: 'plot-whisker' }),
        s('line', { x1: cx - boxW / 4, x2: cx + boxW / 4, y1: scale.y(hi), y2: scale.y(hi), class: 'plot-whisker' }),
        s('line', { x1: cx - boxW / 4, x2: cx + boxW / 4, y1: scale.y(lo), y2: scale.y(lo), class: 'plot-whisker' }),
        s('rect', { x: cx - boxW / 2, y: scale.y(q3), width: boxW, height: Math.max(1, scale.y(q1) - scale.y(q3)),
          fill: colour, 'fill-opacity': 0.22, stroke: colour, 'stroke-width': 2, rx: 3 }),
        s('line', { x1: cx - boxW / 2, x2: cx + boxW / 2, y1: scale.y(med), y2: scale.y(med), stroke: colour,
          'stroke-width': 3, class: 'plot-median' }));
      // The individual values beside the box, spread a little so that ties stay visible.
      values.forEach((v, k) => {
        const outlier = v < lo || v > hi;
        const dx = boxW / 2 + 8 + (k % 3) * 5;
        g.append(s('circle', { cx: cx + dx, cy: scale.y(v), r: outlier ? 4 : 3,
          fill: outlier ? 'none' : colour, stroke: colour, 'stroke-width': outlier ? 2 : 0, 'fill-opacity': 0.8,
          class: outlier ? 'plot-outlier' : 'plot-point' }));
      });
    }
    svg.append(g);
  });
  return svg;
}
