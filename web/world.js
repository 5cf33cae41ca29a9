// WristPilot console: top-down view of a rig on a <canvas> — metric grid with labels,
// the robot's trail and the robot as an oriented 0.63 x 0.51 m rectangle with a heading
// mark. World frame: x forward (drawn to the right), y left (drawn up), theta
// counter-clockwise. HiDPI-aware, resizes with its box, follows the robot; drag to pan,
// wheel or pinch to zoom, double-click to centre.

const TRAIL_MAX = 2000;
const MIN_SCALE = 3;          // px per metre
const MAX_SCALE = 600;
const DEFAULT_SPAN_M = 8;     // metres across the smaller side of the view at start
const FOLLOW_MARGIN = 0.2;    // fraction of the view kept between the robot and the edges
const GAP_M = 3;              // a jump longer than this starts a new trail segment
const GRID_STEPS = [1, 2, 5, 10, 20, 50, 100, 200];

const COLORS = {
  bg: '#0b1220',
  minor: 'rgba(148, 163, 184, 0.13)',
  major: 'rgba(148, 163, 184, 0.28)',
  axis: 'rgba(148, 163, 184, 0.6)',
  label: '#94a3b8',
  trail: [56, 189, 248],
  autonomous: '#38bdf8',
  teleoperated: '#fb923c',
  estop: '#ef4444',
  outline: '#f8fafc',
};

export class WorldView {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {{length?: number, width?: number, onFollowChange?: (follow: boolean) => void}} options
   */
  constructor(canvas, { length = 0.63, width = 0.51, onFollowChange = null } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.size = { length, width };
    this.onFollowChange = onFollowChange;
    this.pose = null;
    this.v = 0;
    this.mode = 'autonomous';
    this.estop = false;
    this.trail = [];            // {x, y, gap}: gap = starts a new segment
    this.cx = 0;                // world point at the centre of the view
    this.cy = 0;
    this.scale = 0;             // px per metre; 0 until the canvas has a size
    this.follow = true;
    this.w = 0;
    this.h = 0;
    this.dpr = 1;
    this.frame = 0;
    this.pointers = new Map();
    this.gesture = null;

    this.observer = new ResizeObserver(() => this.#resize());
    this.observer.observe(canvas);
    this.listeners = [
      ['pointerdown', (e) => this.#pointerDown(e)],
      ['pointermove', (e) => this.#pointerMove(e)],
      ['pointerup', (e) => this.#pointerUp(e)],
      ['pointercancel', (e) => this.#pointerUp(e)],
      ['wheel', (e) => this.#wheel(e), { passive: false }],
      ['dblclick', () => this.centre()],
    ];
    for (const [type, fn, opts] of this.listeners) canvas.addEventListener(type, fn, opts);
    this.onWindowResize = () => this.#resize();
    window.addEventListener('resize', this.onWindowResize);
    this.#resize();
  }

  destroy() {
    this.observer.disconnect();
    for (const [type, fn, opts] of this.listeners) this.canvas.removeEventListener(type, fn, opts);
    window.removeEventListener('resize', this.onWindowResize);
    cancelAnimationFrame(this.frame);
  }

  /** New robot state: pose {x, y, theta} in m / rad, plus what colours it. */
  update({ pose, v = 0, mode = 'autonomous', estop = false }) {
    this.mode = mode;
    this.estop = estop;
    this.v = Number.isFinite(v) ? v : 0;
    if (pose && [pose.x, pose.y, pose.theta].every(Number.isFinite)) {
      const first = !this.pose;
      this.pose = { x: pose.x, y: pose.y, theta: pose.theta };
      this.#record(this.pose);
      if (first) { this.cx = pose.x; this.cy = pose.y; }
      if (this.follow) this.#keepInView();
    }
    this.requestDraw();
  }

  clearTrail() {
    this.trail = [];
    if (this.pose) this.#record(this.pose);
    this.requestDraw();
  }

  /** Centre on the robot and follow it again. */
  centre() {
    if (this.pose) { this.cx = this.pose.x; this.cy = this.pose.y; }
    this.#setFollow(true);
    this.requestDraw();
  }

  /** Zoom to show the whole trail and the robot, then follow. */
  fit() {
    const pts = this.trail.length ? this.trail : (this.pose ? [this.pose] : []);
    if (!pts.length || !this.w) { this.centre(); return; }
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const p of pts) {
      x0 = Math.min(x0, p.x); x1 = Math.max(x1, p.x);
      y0 = Math.min(y0, p.y); y1 = Math.max(y1, p.y);
    }
    const spanX = Math.max(x1 - x0, 4) * 1.25 + 1;
    const spanY = Math.max(y1 - y0, 4) * 1.25 + 1;
    this.scale = clamp(Math.min(this.w / spanX, this.h / spanY), MIN_SCALE, MAX_SCALE);
    this.cx = (x0 + x1) / 2;
    this.cy = (y0 + y1) / 2;
    this.#setFollow(true);
    this.#keepInView();
    this.requestDraw();
  }

  /** Zoom by `factor` about a screen point (CSS px; default: the view's centre). */
  zoom(factor, sx = this.w / 2, sy = this.h / 2) {
    if (!this.scale) return;
    const wx = this.cx + (sx - this.w / 2) / this.scale;
    const wy = this.cy - (sy - this.h / 2) / this.scale;
    this.scale = clamp(this.scale * factor, MIN_SCALE, MAX_SCALE);
    this.cx = wx - (sx - this.w / 2) / this.scale;
    this.cy = wy + (sy - this.h / 2) / this.scale;
    if (this.follow) this.#keepInView();
    this.requestDraw();
  }

  requestDraw() {
    if (!this.frame) this.frame = requestAnimationFrame(() => { this.frame = 0; this.#draw(); });
  }

  // ------------------------------------------------------------ model

  #record(p) {
    const last = this.trail[this.trail.length - 1];
    if (last) {
      const d = Math.hypot(p.x - last.x, p.y - last.y);
      if (d < 0.01) return;
      this.trail.push({ x: p.x, y: p.y, gap: d > GAP_M });
    } else {
      this.trail.push({ x: p.x, y: p.y, gap: true });
    }
    if (this.trail.length > TRAIL_MAX) this.trail.splice(0, this.trail.length - TRAIL_MAX);
  }

  #setFollow(on) {
    if (this.follow === on) return;
    this.follow = on;
    this.onFollowChange?.(on);
  }

  #keepInView() {
    if (!this.pose || !this.scale) return;
    const m = FOLLOW_MARGIN * Math.min(this.w, this.h);
    const [sx, sy] = this.#toScreen(this.pose.x, this.pose.y);
    if (sx < m) this.cx -= (m - sx) / this.scale;
    else if (sx > this.w - m) this.cx += (sx - (this.w - m)) / this.scale;
    if (sy < m) this.cy += (m - sy) / this.scale;
    else if (sy > this.h - m) this.cy -= (sy - (this.h - m)) / this.scale;
  }

  #toScreen(x, y) {
    return [this.w / 2 + (x - this.cx) * this.scale, this.h / 2 - (y - this.cy) * this.scale];
  }

  #resize() {
    const rect = this.canvas.getBoundingClientRect();
    const w = Math.round(rect.width);
    const h = Math.round(rect.height);
    const dpr = window.devicePixelRatio || 1;
    if (w === this.w && h === this.h && dpr === this.dpr) return;
    this.w = w;
    this.h = h;
    this.dpr = dpr;
    this.canvas.width = Math.max(1, Math.round(w * dpr));
    this.canvas.height = Math.max(1, Math.round(h * dpr));
    if (!this.scale && w && h) this.scale = Math.min(w, h) / DEFAULT_SPAN_M;
    if (this.follow) this.#keepInView();
    this.requestDraw();
  }

  // ------------------------------------------------------------ input

  #pointerDown(e) {
    this.canvas.setPointerCapture?.(e.pointerId);
    this.pointers.set(e.pointerId, { x: e.offsetX, y: e.offsetY });
    this.gesture = null;
  }

  #pointerMove(e) {
    const prev = this.pointers.get(e.pointerId);
    if (!prev || !this.scale) return;
    const pts = [...this.pointers.values()];
    if (pts.length === 1) {
      const dx = e.offsetX - prev.x;
      const dy = e.offsetY - prev.y;
      if (!this.gesture) {
        this.gesture = { moved: 0 };
      }
      this.gesture.moved += Math.abs(dx) + Math.abs(dy);
      if (this.gesture.moved > 4) {
        this.#setFollow(false);
        this.cx -= dx / this.scale;
        this.cy += dy / this.scale;
        this.requestDraw();
      }
    } else if (pts.length === 2) {
      const other = pts.find((p) => p !== prev);
      const before = Math.hypot(prev.x - other.x, prev.y - other.y);
      const after = Math.hypot(e.offsetX - other.x, e.offsetY - other.y);
      if (before > 10 && after > 10) {
        this.zoom(after / before, (e.offsetX + other.x) / 2, (e.offsetY + other.y) / 2);
      }
    }
    prev.x = e.offsetX;
    prev.y = e.offsetY;
  }

  #pointerUp(e) {
    this.pointers.delete(e.pointerId);
    if (!this.pointers.size) this.gesture = null;
  }

  #wheel(e) {
    e.preventDefault();
    const delta = e.deltaMode === 1 ? e.deltaY * 16 : e.deltaY;
    this.zoom(Math.exp(-delta * 0.0015), e.offsetX, e.offsetY);
  }

  // ------------------------------------------------------------ drawing

  #draw() {
    const { ctx, w, h, dpr } = this;
    if (!w || !h || !this.scale) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = COLORS.bg;
    ctx.fillRect(0, 0, w, h);
    this.#drawGrid();
    this.#drawTrail();
    this.#drawRobot();
    this.#drawLegend();
  }

  #drawGrid() {
    const { ctx, w, h, scale } = this;
    const step = GRID_STEPS.find((s) => s * scale >= 24) ?? GRID_STEPS[GRID_STEPS.length - 1];
    const labelStep = GRID_STEPS.find((s) => s >= step && s % step === 0 && s * scale >= 64) ?? step * 10;
    const major = step * 5;
    const x0 = this.cx - w / 2 / scale;
    const x1 = this.cx + w / 2 / scale;
    const y0 = this.cy - h / 2 / scale;
    const y1 = this.cy + h / 2 / scale;
    const near = (a, b) => Math.abs(a - b) < 1e-6;

    const line = (style, width, draw) => {
      ctx.strokeStyle = style;
      ctx.lineWidth = width;
      ctx.beginPath();
      draw();
      ctx.stroke();
    };
    for (const [style, width, pick] of [
      [COLORS.minor, 1, (v) => !near(v % major, 0) && v !== 0],
      [COLORS.major, 1, (v) => near(v % major, 0) && v !== 0],
      [COLORS.axis, 1.5, (v) => v === 0],
    ]) {
      line(style, width, () => {
        for (let k = Math.ceil(x0 / step); k * step <= x1; k++) {
          const v = k * step;
          if (!pick(Math.abs(v))) continue;
          const sx = Math.round(this.#toScreen(v, 0)[0]) + 0.5;
          ctx.moveTo(sx, 0);
          ctx.lineTo(sx, h);
        }
        for (let k = Math.ceil(y0 / step); k * step <= y1; k++) {
          const v = k * step;
          if (!pick(Math.abs(v))) continue;
          const sy = Math.round(this.#toScreen(0, v)[1]) + 0.5;
          ctx.moveTo(0, sy);
          ctx.lineTo(w, sy);
        }
      });
    }

    ctx.font = '12px system-ui, sans-serif';
    ctx.fillStyle = COLORS.label;
    ctx.textBaseline = 'bottom';
    ctx.textAlign = 'center';
    for (let k = Math.ceil(x0 / labelStep); k * labelStep <= x1; k++) {
      const v = k * labelStep;
      const sx = this.#toScreen(v, 0)[0];
      if (sx < 40 || sx > w - 20) continue;
      ctx.fillText(`${v} m`, sx, h - 4);
    }
    ctx.textAlign = 'left';
    ctx.textBaseline = 'middle';
    for (let k = Math.ceil(y0 / labelStep); k * labelStep <= y1; k++) {
      const v = k * labelStep;
      const sy = this.#toScreen(0, v)[1];
      if (sy < 64 || sy > h - 24) continue; // keep clear of the toolbar and the x labels
      ctx.fillText(`${v} m`, 5, sy);
    }
  }

  #drawTrail() {
    const { ctx, trail } = this;
    if (trail.length < 2) return;
    const chunks = 6; // older parts fainter
    const per = Math.ceil(trail.length / chunks);
    ctx.lineWidth = 2;
    ctx.lineJoin = 'round';
    ctx.lineCap = 'round';
    const [r, g, b] = COLORS.trail;
    for (let c = 0; c < chunks; c++) {
      const start = c * per;
      const end = Math.min(trail.length - 1, (c + 1) * per);
      if (start >= end) break;
      ctx.strokeStyle = `rgba(${r}, ${g}, ${b}, ${0.2 + 0.65 * ((c + 1) / chunks)})`;
      ctx.beginPath();
      for (let i = start; i <= end; i++) {
        const p = trail[i];
        const [sx, sy] = this.#toScreen(p.x, p.y);
        if (i === start || p.gap) ctx.moveTo(sx, sy);
        else ctx.lineTo(sx, sy);
      }
      ctx.stroke();
    }
  }

  #drawRobot() {
    if (!this.pose) return;
    const { ctx, scale, w, h } = this;
    const { x, y, theta } = this.pose;
    const [sx, sy] = this.#toScreen(x, y);
    const color = this.estop ? COLORS.estop : (COLORS[this.mode] ?? COLORS.autonomous);

    if (sx < -20 || sx > w + 20 || sy < -20 || sy > h + 20) {
      this.#drawOffscreenMarker(sx, sy, color);
      return;
    }
    // Draw at least 18 px long so that the heading stays readable when zoomed out.
    const k = Math.max(1, 18 / (this.size.length * scale));
    const L = this.size.length * scale * k;
    const W = this.size.width * scale * k;

    ctx.save();
    ctx.translate(sx, sy);
    ctx.rotate(-theta);

    if (Math.abs(this.v) > 0.01) { // where it will be in 1 s
      ctx.strokeStyle = color;
      ctx.globalAlpha = 0.7;
      ctx.setLineDash([5, 4]);
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(Math.sign(this.v) * L / 2, 0);
      ctx.lineTo(this.v * scale + Math.sign(this.v) * L / 2, 0);
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.globalAlpha = 1;
    }

    roundedRect(ctx, -L / 2, -W / 2, L, W, Math.min(6, W * 0.18));
    ctx.fillStyle = color;
    ctx.globalAlpha = 0.88;
    ctx.fill();
    ctx.globalAlpha = 1;
    ctx.lineWidth = this.estop ? 3 : 1.5;
    ctx.strokeStyle = this.estop ? '#fff' : COLORS.outline;
    ctx.stroke();

    // heading mark: a triangle in the front half
    ctx.fillStyle = '#0b1220';
    ctx.beginPath();
    ctx.moveTo(L * 0.44, 0);
    ctx.lineTo(L * 0.02, -W * 0.3);
    ctx.lineTo(L * 0.02, W * 0.3);
    ctx.closePath();
    ctx.fill();
    ctx.restore();
  }

  #drawOffscreenMarker(sx, sy, color) {
    const { ctx, w, h } = this;
    const px = clamp(sx, 18, w - 18);
    const py = clamp(sy, 18, h - 18);
    const angle = Math.atan2(sy - py, sx - px);
    ctx.save();
    ctx.translate(px, py);
    ctx.rotate(angle);
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.moveTo(12, 0);
    ctx.lineTo(-8, -9);
    ctx.lineTo(-8, 9);
    ctx.closePath();
    ctx.fill();
    ctx.restore();
  }

  #drawLegend() {
    const { ctx, w, h, scale } = this;
    // axes glyph: x to the right, y up
    const ox = w - 58;
    const oy = h - 40;
    ctx.strokeStyle = COLORS.label;
    ctx.fillStyle = COLORS.label;
    ctx.lineWidth = 1.5;
    arrow(ctx, ox, oy, ox + 30, oy);
    arrow(ctx, ox, oy, ox, oy - 30);
    ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.textBaseline = 'middle';
    ctx.fillText('x', ox + 34, oy);
    ctx.textAlign = 'center';
    ctx.textBaseline = 'bottom';
    ctx.fillText('y', ox, oy - 32);

    // scale bar
    const bar = GRID_STEPS.find((s) => s * scale >= 50) ?? 100;
    const len = bar * scale;
    const bx = w - 80 - len;
    const by = h - 24;
    ctx.beginPath();
    ctx.moveTo(bx, by - 5);
    ctx.lineTo(bx, by);
    ctx.lineTo(bx + len, by);
    ctx.lineTo(bx + len, by - 5);
    ctx.stroke();
    ctx.textAlign = 'center';
    ctx.textBaseline = 'bottom';
    ctx.fillText(`${bar} m`, bx + len / 2, by - 3);
  }
}

function clamp(v, lo, hi) {
  return Math.min(hi, Math.max(lo, v));
}

function roundedRect(ctx, x, y, w, h, r) {
  ctx.beginPath();
  ctx.moveTo(x + r, y);
  ctx.arcTo(x + w, y, x + w, y + h, r);
  ctx.arcTo(x + w, y + h, x, y + h, r);
  ctx.arcTo(x, y + h, x, y, r);
  ctx.arcTo(x, y, x + w, y, r);
  ctx.closePath();
}

function arrow(ctx, x0, y0, x1, y1) {
  const a = Math.atan2(y1 - y0, x1 - x0);
  ctx.beginPath();
  ctx.moveTo(x0, y0);
  ctx.lineTo(x1, y1);
  ctx.moveTo(x1 - 6 * Math.cos(a - 0.5), y1 - 6 * Math.sin(a - 0.5));
  ctx.lineTo(x1, y1);
  ctx.lineTo(x1 - 6 * Math.cos(a + 0.5), y1 - 6 * Math.sin(a + 0.5));
  ctx.stroke();
}
