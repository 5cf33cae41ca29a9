// Training page, the plot: the open recording's stream with its epochs and prompts on a
// canvas, the segmenter's cuts as bands over it, and dragging an epoch's edges. Methods
// of TrainingPage (training.js mixes them in), so `this` is the page.

import { fill, h } from './dom.js';
import { secsSpan } from './format.js';

const HANDLE_PX = 14;         // how near (css px) a pointer must be to grab a boundary
const MIN_EPOCH_MS = 40;
const CHANNEL_COLOURS = ['#f87171', '#4ade80', '#60a5fa', '#fbbf24', '#c084fc', '#22d3ee'];
const STATUS_COLOURS = {
  proposed: [250, 204, 21], accepted: [34, 197, 94], rejected: [148, 163, 184],
};
const PAD = { left: 52, right: 12, top: 34, bottom: 26, gap: 14 };
const CUT_COLOURS = { matched: '56,189,248', unmatched: '248,113,113' };

export const streamPlot = {
  t0() { const d = this.recording && this.recording.data; return d && d.length ? d[0][0] : 0; },
  t1() { const d = this.recording && this.recording.data; return d && d.length ? d[d.length - 1][0] : 1; },

  geometry() {
    const c = this.el.plot;
    const w = c.clientWidth;
    const h = c.clientHeight;
    const left = PAD.left;
    const right = w - PAD.right;
    const t0 = this.t0();
    const span = Math.max(1, this.t1() - t0);
    return {
      w, h, left, right, t0, span,
      x: (ms) => left + ((ms - t0) / span) * (right - left),
      ms: (x) => t0 + ((x - left) / (right - left)) * span,
    };
  },

  draw() {
    const c = this.el.plot;
    if (!c || !this.recording || this.el.view.hidden) return;
    const dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth;
    const h = c.clientHeight;
    if (!w || !h) return;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
    }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const geo = this.geometry();
    const data = this.recording.data || [];
    c.dataset.left = geo.left;
    c.dataset.right = geo.right;
    c.dataset.t0 = geo.t0;
    c.dataset.t1 = geo.t0 + geo.span;
    const bandH = (h - PAD.top - PAD.bottom - PAD.gap) / 2;
    const bands = [
      { name: 'accel (m/s²)', top: PAD.top, cols: [1, 2, 3] },
      { name: 'gyro (rad/s)', top: PAD.top + bandH + PAD.gap, cols: [4, 5, 6] },
    ];
    g.font = '12px system-ui, sans-serif';
    g.textBaseline = 'middle';

    this.drawCuts(geo, h);

    // epochs (under the traces)
    for (const ep of this.epochs) {
      const [r, gg, b] = STATUS_COLOURS[ep.status] || STATUS_COLOURS.proposed;
      const x0 = geo.x(ep.start_ms);
      const x1 = geo.x(ep.end_ms);
      g.fillStyle = `rgba(${r},${gg},${b},0.16)`;
      g.fillRect(x0, PAD.top, x1 - x0, h - PAD.top - PAD.bottom);
      g.strokeStyle = `rgba(${r},${gg},${b},0.95)`;
      g.lineWidth = this.drag && this.drag.id === ep.id ? 3 : 2;
      g.beginPath();
      g.moveTo(x0, PAD.top); g.lineTo(x0, h - PAD.bottom);
      g.moveTo(x1, PAD.top); g.lineTo(x1, h - PAD.bottom);
      g.stroke();
      g.fillStyle = `rgb(${r},${gg},${b})`;
      g.textAlign = 'center';
      g.fillText(ep.gesture, (x0 + x1) / 2, PAD.top - 8);
    }

    // bands and traces
    for (const band of bands) {
      let lo = Infinity;
      let hi = -Infinity;
      for (const row of data) for (const k of band.cols) { if (row[k] < lo) lo = row[k]; if (row[k] > hi) hi = row[k]; }
      if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
      if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
      const y = (v) => band.top + bandH - ((v - lo) / (hi - lo)) * bandH;
      g.strokeStyle = '#273244';
      g.lineWidth = 1;
      g.strokeRect(geo.left, band.top, geo.right - geo.left, bandH);
      g.fillStyle = '#94a3b8';
      g.textAlign = 'right';
      g.fillText(hi.toFixed(1), geo.left - 6, band.top + 6);
      g.fillText(lo.toFixed(1), geo.left - 6, band.top + bandH - 6);
      g.save();
      g.translate(12, band.top + bandH / 2);
      g.rotate(-Math.PI / 2);
      g.textAlign = 'center';
      g.fillText(band.name, 0, 0);
      g.restore();
      const step = Math.max(1, Math.floor(data.length / ((geo.right - geo.left) * 2)));
      band.cols.forEach((k) => {
        g.strokeStyle = CHANNEL_COLOURS[k - 1];
        g.lineWidth = 1.25;
        g.beginPath();
        for (let i = 0; i < data.length; i += step) {
          const px = geo.x(data[i][0]);
          const py = y(data[i][k]);
          if (i === 0) g.moveTo(px, py); else g.lineTo(px, py);
        }
        g.stroke();
      });
    }

    // legend
    const names = (this.recording.columns || ['t_ms', 'ax', 'ay', 'az', 'gx', 'gy', 'gz']).slice(1);
    g.textAlign = 'left';
    let lx = geo.left;
    names.forEach((n, i) => {
      g.fillStyle = CHANNEL_COLOURS[i];
      g.fillRect(lx, 6, 12, 3);
      g.fillText(n, lx + 15, 8);
      lx += 44;
    });

    // prompt marks
    g.setLineDash([4, 4]);
    for (const [gesture, t] of this.recording.prompts || []) {
      const px = geo.x(t);
      g.strokeStyle = 'rgba(56,189,248,0.7)';
      g.lineWidth = 1;
      g.beginPath(); g.moveTo(px, PAD.top); g.lineTo(px, h - PAD.bottom); g.stroke();
      g.fillStyle = '#38bdf8';
      g.beginPath(); g.moveTo(px, h - PAD.bottom); g.lineTo(px - 5, h - PAD.bottom + 7); g.lineTo(px + 5, h - PAD.bottom + 7); g.fill();
      void gesture;
    }
    g.setLineDash([]);

    // time axis (s from the start)
    const seconds = geo.span / 1000;
    const tick = [0.5, 1, 2, 5, 10, 20, 30, 60, 120].find((s) => seconds / s <= 12) || 300;
    g.fillStyle = '#94a3b8';
    g.textAlign = 'center';
    for (let s = 0; s <= seconds + 1e-9; s += tick) {
      const px = geo.x(geo.t0 + s * 1000);
      g.fillText(`${+s.toFixed(1)}`, px, h - 8);
    }
    g.textAlign = 'right';
    g.fillText('t (s)', geo.left - 8, h - 8);
  },

  // The cuts as bands over the plot (elements, so that they can be pointed at): dashed
  // edges, blue when the segment performs an epoch, red when it performs none.
  drawCuts(geo, height) {
    const layer = this.el.cutBands;
    fill(layer);
    layer.style.top = `${this.el.plot.offsetTop}px`;
    layer.style.height = `${height}px`;
    const c = this.cuts;
    this.el.plot.dataset.cuts = c ? c.segments.length : '';
    if (!c) return;
    c.segments.forEach((seg, i) => {
      const x0 = geo.x(seg.start_s * 1000);
      const x1 = Math.max(x0 + 2, geo.x(seg.end_s * 1000));
      const rgb = seg.epoch == null ? CUT_COLOURS.unmatched : CUT_COLOURS.matched;
      const band = h('div', { className: 'tr-cut',
        dataset: { start: seg.start_s, end: seg.end_s, epoch: seg.epoch == null ? '' : seg.epoch },
        title: `segment ${i + 1}: ${secsSpan(seg.start_s * 1000 - geo.t0, seg.end_s * 1000 - geo.t0)}, ` +
          (seg.epoch == null ? 'no epoch' : `epoch ${seg.epoch + 1} (${seg.gesture})`) });
      Object.assign(band.style, {
        position: 'absolute', left: `${x0}px`, width: `${x1 - x0}px`, top: `${PAD.top - 4}px`,
        bottom: `${PAD.bottom - 4}px`, background: `rgba(${rgb},0.10)`,
        borderLeft: `2px dashed rgba(${rgb},0.9)`, borderRight: `2px dashed rgba(${rgb},0.9)`,
        borderTop: `4px solid rgba(${rgb},0.9)`, boxSizing: 'border-box',
      });
      layer.append(band);
    });
  },

  hit(e) {
    const geo = this.geometry();
    const rect = this.el.plot.getBoundingClientRect();
    const x = e.clientX - rect.left;
    let best = null;
    for (const ep of this.epochs) {
      for (const edge of ['start_ms', 'end_ms']) {
        const d = Math.abs(geo.x(ep[edge]) - x);
        if (d <= HANDLE_PX && (!best || d < best.d)) best = { id: ep.id, edge, d };
      }
    }
    return { best, x, geo };
  },

  pointerDown(e) {
    if (!this.recording) return;
    const { best } = this.hit(e);
    if (!best) return;
    e.preventDefault();
    this.drag = { id: best.id, edge: best.edge, pointerId: e.pointerId };
    try { this.el.plot.setPointerCapture(e.pointerId); } catch { /* ignore */ }
    this.draw();
  },

  pointerMove(e) {
    if (!this.drag) {
      if (this.recording && e.pointerType === 'mouse') this.el.plot.style.cursor = this.hit(e).best ? 'ew-resize' : '';
      return;
    }
    if (e.pointerId !== this.drag.pointerId) return;
    e.preventDefault();
    const { x, geo } = this.hit(e);
    const ep = this.epochs.find((p) => p.id === this.drag.id);
    if (!ep) return;
    let ms = Math.round(geo.ms(x));
    if (this.drag.edge === 'start_ms') ms = Math.min(Math.max(ms, this.t0()), ep.end_ms - MIN_EPOCH_MS);
    else ms = Math.max(Math.min(ms, this.t1()), ep.start_ms + MIN_EPOCH_MS);
    if (ms !== ep[this.drag.edge]) {
      ep[this.drag.edge] = ms;
      this.dirty.add(ep.id);
      this.draw();
    }
  },

  pointerUp(e) {
    if (!this.drag || e.pointerId !== this.drag.pointerId) return;
    this.drag = null;
    try { this.el.plot.releasePointerCapture(e.pointerId); } catch { /* ignore */ }
    this.renderEpochs();
    this.draw();
  },
};
