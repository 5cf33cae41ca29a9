// WristPilot console: top-down view of a rig on a <canvas> — metric grid with labels,
// the course when the rig has one (area edge and walls, start and goal zones, gates:
// the next one highlighted, passed ones dimmed; pins: standing, touched in amber,
// knocked down in grey, lying), the robot's trail and the robot as its real footprint
// (a P3-AT: 0.508 x 0.497 m, or the size the course API gives) with a heading mark.
// World frame: x forward (drawn to the right), y left (drawn up), theta
// counter-clockwise. HiDPI-aware, resizes with its box, follows the robot; drag to pan,
// wheel or pinch to zoom, double-click to centre.
//
// For tests (never pixels): the canvas carries data-course, data-pins,
// data-pins-standing, data-pins-touched, data-pins-knocked, data-walls, data-gates,
// data-next-gate, data-robot-x, data-robot-y, data-robot-theta and data-trail-points.

const TRAIL_MAX = 2000;
const MIN_SCALE = 3;          // px per metre
const MAX_SCALE = 600;
const DEFAULT_SPAN_M = 8;     // metres across the smaller side of the view at start
const FOLLOW_MARGIN = 0.2;    // fraction of the view kept between the robot and the edges
const GAP_M = 3;              // a jump longer than this starts a new trail segment
const GRID_STEPS = [1, 2, 5, 10, 20, 50, 100, 200];
const COURSE_FOLLOW_MARGIN = 0.04; // with a course in view: follow only at the very edge
const P3AT = { length: 0.508, width: 0.497 };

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
  area: 'rgba(148, 163, 184, 0.06)',
  wall: '#e2e8f0',
  start: [56, 189, 248],
  goal: [34, 197, 94],
  gateNext: '#4ade80',
  gatePassed: 'rgba(74, 222, 128, 0.28)',
  gateLater: 'rgba(250, 204, 21, 0.6)',
  pin: '#f8fafc',
  pinBand: '#ef4444',
  pinTouched: '#f59e0b',
  pinKnocked: '#64748b',
};

export class WorldView {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {{length?: number, width?: number, onFollowChange?: (follow: boolean) => void}} options
   *   length, width: the robot's footprint in metres (default a P3-AT's)
   */
  constructor(canvas, { length = P3AT.length, width = P3AT.width, onFollowChange = null } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.size = { length, width };
    this.course = null;         // the course's geometry (GET /api/courses entry), or null
    this.courseState = { touched: new Set(), knocked: new Set(), nextGate: 0 };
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

  /** New robot state: pose {x, y, theta} in m / rad, plus what colours it. With
   *  record false the pose is shown but not added to the trail (a replay sets its own). */
  update({ pose, v = 0, mode = 'autonomous', estop = false, record = true }) {
    this.mode = mode;
    this.estop = estop;
    this.v = Number.isFinite(v) ? v : 0;
    if (pose && [pose.x, pose.y, pose.theta].every(Number.isFinite)) {
      const first = !this.pose;
      this.pose = { x: pose.x, y: pose.y, theta: pose.theta };
      if (record) this.#record(this.pose);
      if (first && !this.course) { this.cx = pose.x; this.cy = pose.y; }
      if (this.follow) this.#keepInView();
      this.canvas.dataset.robotX = pose.x.toFixed(3);
      this.canvas.dataset.robotY = pose.y.toFixed(3);
      this.canvas.dataset.robotTheta = pose.theta.toFixed(4);
      this.canvas.dataset.trailPoints = String(this.trail.length);
    }
    this.requestDraw();
  }

  /**
   * The course to draw (an entry of GET /api/courses, or the `course` of
   * GET /api/rigs/{rig}/course), or null for none; `robot` {length, width} in metres
   * when the API gives the footprint. A new course is fitted into the view.
   */
  setCourse(course, robot = null) {
    const before = this.course ? this.course.name : null;
    this.course = course && course.area ? course : null;
    if (robot && robot.length > 0 && robot.width > 0) this.size = { length: robot.length, width: robot.width };
    const d = this.canvas.dataset;
    const c = this.course;
    d.course = c ? String(c.name ?? '') : '';
    d.pins = String(c ? (c.pins || []).length : 0);
    d.walls = String(c ? (c.walls || []).length : 0);
    d.gates = String(c ? (c.gates || []).length : 0);
    if ((c ? c.name : null) !== before) {
      // Another course: its own state, and the old trail meant nothing on it.
      this.courseState = { touched: new Set(), knocked: new Set(), nextGate: 0 };
      if (before !== null) { this.trail = []; this.canvas.dataset.trailPoints = '0'; }
      if (c) this.fitCourse();
    }
    this.#exposeCourseState();
    this.requestDraw();
  }

  /** The course's live state: {touched: [pin indices], knocked: [...], nextGate: n}
   *  (the API's touched_pins, knocked_pins, next_gate). */
  setCourseState({ touched = [], knocked = [], nextGate = 0 } = {}) {
    this.courseState = {
      touched: new Set(touched), knocked: new Set(knocked),
      nextGate: Number.isInteger(nextGate) ? nextGate : 0,
    };
    this.#exposeCourseState();
    this.requestDraw();
  }

  #exposeCourseState() {
    const d = this.canvas.dataset;
    const n = this.course ? (this.course.pins || []).length : 0;
    const { touched, knocked, nextGate } = this.courseState;
    let t = 0, k = 0;
    for (let i = 0; i < n; i++) {
      if (knocked.has(i)) k++;
      else if (touched.has(i)) t++;
    }
    d.pinsStanding = String(n - k);
    d.pinsTouched = String(t);
    d.pinsKnocked = String(k);
    d.nextGate = String(nextGate);
  }

  /** Replace the trail by these points ({x, y}, in order): a replay's path so far. */
  setTrail(points) {
    this.trail = [];
    let last = null;
    for (const p of points) {
      if (!Number.isFinite(p.x) || !Number.isFinite(p.y)) continue;
      const d = last ? Math.hypot(p.x - last.x, p.y - last.y) : Infinity;
      if (last && d < 0.005) continue;
      this.trail.push({ x: p.x, y: p.y, gap: !last || d > GAP_M });
      last = p;
    }
    this.canvas.dataset.trailPoints = String(this.trail.length);
    this.requestDraw();
  }

  /** Show the whole course (and the trail), then follow the robot at the edges only. */
  fitCourse() {
    const c = this.course;
    if (!c) { this.fit(); return; }
    if (!this.w || !this.h) { this.pendingFit = true; return; }
    const [x0, y0] = c.area.min;
    const [x1, y1] = c.area.max;
    const spanX = (x1 - x0) * 1.06 + 0.4;
    const spanY = (y1 - y0) * 1.06 + 0.4;
    this.scale = clamp(Math.min(this.w / spanX, this.h / spanY), MIN_SCALE, MAX_SCALE);
    this.cx = (x0 + x1) / 2;
    this.cy = (y0 + y1) / 2;
    this.autoFit = true; // refitted when the view changes size, until panned or zoomed
    this.#setFollow(true);
    this.#keepInView();
    this.requestDraw();
  }

  /** Forget the trail: it starts again from where the robot is now. */
  clearTrail() {
    this.trail = [];
    if (this.pose) this.#record(this.pose);
    this.canvas.dataset.trailPoints = String(this.trail.length);
    this.requestDraw();
  }

  /** Centre on the robot and follow it again. */
  centre() {
    this.autoFit = false;
    if (this.pose) { this.cx = this.pose.x; this.cy = this.pose.y; }
    this.#setFollow(true);
    this.requestDraw();
  }

  /** Zoom to show the whole trail and the robot (the course, when there is one), then follow. */
  fit() {
    if (this.course) { this.fitCourse(); return; }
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
    this.autoFit = false;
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
    this.canvas.dataset.trailPoints = String(this.trail.length);
  }

  #setFollow(on) {
    if (this.follow === on) return;
    this.follow = on;
    this.onFollowChange?.(on);
  }

  #keepInView() {
    if (!this.pose || !this.scale) return;
    const m = (this.course ? COURSE_FOLLOW_MARGIN : FOLLOW_MARGIN) * Math.min(this.w, this.h);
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
    if ((this.pendingFit || (this.autoFit && this.course)) && w && h) { this.pendingFit = false; this.fitCourse(); }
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
        this.autoFit = false;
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
    this.#drawCourse();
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

  #drawCourse() {
    const c = this.course;
    if (!c) return;
    const { ctx, scale } = this;
    const S = (x, y) => this.#toScreen(x, y);
    const rectPath = (r) => {
      const [ax, ay] = S(r.min[0], r.max[1]);
      const [bx, by] = S(r.max[0], r.min[1]);
      ctx.beginPath();
      ctx.rect(ax, ay, bx - ax, by - ay);
      return [ax, ay, bx, by];
    };
    ctx.save();
    // the area's floor
    rectPath(c.area);
    ctx.fillStyle = COLORS.area;
    ctx.fill();

    // start and goal zones
    ctx.font = '600 12px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.textBaseline = 'top';
    for (const [zone, rgb, label] of [[c.start && c.start.zone, COLORS.start, 'START'], [c.goal, COLORS.goal, 'GOAL']]) {
      if (!zone) continue;
      const [ax, ay] = rectPath(zone);
      ctx.fillStyle = `rgba(${rgb.join(', ')}, 0.13)`;
      ctx.fill();
      ctx.setLineDash([6, 5]);
      ctx.lineWidth = 1.5;
      ctx.strokeStyle = `rgba(${rgb.join(', ')}, 0.7)`;
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = `rgba(${rgb.join(', ')}, 0.95)`;
      ctx.fillText(label, ax + 5, ay + 5);
    }

    // gates: passed dimmed, the next one highlighted, later ones dashed
    const { touched, knocked, nextGate } = this.courseState;
    (c.gates || []).forEach((g, i) => {
      const [ax, ay] = S(g[0], g[1]);
      const [bx, by] = S(g[2], g[3]);
      const next = i === nextGate;
      ctx.strokeStyle = i < nextGate ? COLORS.gatePassed : next ? COLORS.gateNext : COLORS.gateLater;
      ctx.lineWidth = next ? 5 : 2.5;
      ctx.setLineDash(i < nextGate ? [] : next ? [10, 6] : [6, 6]);
      ctx.lineCap = 'butt';
      ctx.beginPath();
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx, by);
      ctx.stroke();
      ctx.setLineDash([]);
      // its number in a disc at the middle
      const mx = (ax + bx) / 2;
      const my = (ay + by) / 2;
      ctx.beginPath();
      ctx.arc(mx, my, 10, 0, 2 * Math.PI);
      ctx.fillStyle = i < nextGate ? '#14532d' : next ? COLORS.gateNext : '#422006';
      ctx.fill();
      ctx.fillStyle = next ? '#052e16' : '#e2e8f0';
      ctx.textAlign = 'center';
      ctx.textBaseline = 'middle';
      ctx.fillText(String(i + 1), mx, my + 0.5);
    });

    // walls and the area's edges
    ctx.strokeStyle = COLORS.wall;
    ctx.lineWidth = Math.max(3, 0.05 * scale);
    ctx.lineCap = 'square';
    ctx.beginPath();
    const [ax0, ay0, bx0, by0] = [...S(c.area.min[0], c.area.max[1]), ...S(c.area.max[0], c.area.min[1])];
    ctx.rect(ax0, ay0, bx0 - ax0, by0 - ay0);
    for (const wall of c.walls || []) {
      const [ax, ay] = S(wall[0], wall[1]);
      const [bx, by] = S(wall[2], wall[3]);
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx, by);
    }
    ctx.stroke();

    // pins: standing (white, a red band), touched (amber), knocked (grey, lying)
    const r = Math.max(3.5, (c.pin_radius || 0.05) * scale);
    (c.pins || []).forEach((pin, i) => {
      const [px, py] = S(pin[0], pin[1]);
      if (knocked.has(i)) {
        const a = 0.6 + i * 2.1; // each lies its own way
        const len = Math.max(12, 0.3 * scale);
        ctx.save();
        ctx.translate(px, py);
        ctx.rotate(a);
        ctx.strokeStyle = COLORS.pinKnocked;
        ctx.lineWidth = 2 * r;
        ctx.lineCap = 'round';
        ctx.beginPath();
        ctx.moveTo(0, 0);
        ctx.lineTo(len, 0);
        ctx.stroke();
        ctx.restore();
        return;
      }
      ctx.beginPath();
      ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.fillStyle = touched.has(i) ? COLORS.pinTouched : COLORS.pin;
      ctx.fill();
      ctx.lineWidth = Math.max(1.5, r * 0.35);
      ctx.strokeStyle = touched.has(i) ? '#78350f' : COLORS.pinBand;
      ctx.stroke();
    });
    ctx.restore();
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
