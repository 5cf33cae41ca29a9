// WristPilot console: the robot's-eye view, rendered from the simulated world (the
// course's walls, the area's edges and its pins) at the robot's pose. The original
// study's remote operator in the building saw only the robot's camera; this is its
// stand-in.
//
// A ray caster on a 2D canvas: one ray per pixel column through a pinhole camera
// (horizontal field of view FOV, default 65 degrees) mounted CAMERA_FORWARD_M ahead of
// the robot's centre at EYE_HEIGHT_M. Walls are WALL_HEIGHT_M tall and shaded by
// distance and by the angle they face; pins are cylinders PIN_HEIGHT_M tall (white with
// a red band standing, amber once touched, low and grey once knocked down); the floor is
// cast per pixel with a 1 m grid, the start zone in blue, the goal in green and the next
// gate as a bright green line on the floor. Between the rig's 10 Hz state frames the
// pose is extrapolated from v and omega (for at most EXTRAPOLATE_S), so the view moves
// smoothly while driving.
//
// For tests: the canvas carries data-visible-walls (distinct walls, edges included, hit
// by at least one ray in the last frame), data-visible-pins and data-frames.

const FOV = (65 * Math.PI) / 180;
const EYE_HEIGHT_M = 0.45;
const CAMERA_FORWARD_M = 0.2;
const WALL_HEIGHT_M = 1.0;
const PIN_HEIGHT_M = 0.35;
const KNOCKED_HEIGHT_M = 0.07;
const FOG_M = 14;             // distance at which everything has faded into the haze
const MAX_WIDTH_PX = 720;      // render at most this many columns (CSS scales the canvas)
const EXTRAPOLATE_S = 0.15;
const NEAR_M = 0.02;
const MIN_FRAME_MS = 30;

const SKY_TOP = [15, 23, 42];
const SKY_HORIZON = [51, 65, 85];
const FLOOR = [38, 44, 56];
const FLOOR_LINE = [71, 85, 105];
const START = [37, 99, 235];
const GOAL = [22, 163, 74];
const GATE = [74, 222, 128];
const WALL = [214, 211, 209];
const HAZE = [51, 65, 85];

export class FirstPersonView {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas, { fov = FOV } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d', { alpha: false });
    this.fov = fov;
    this.course = null;
    this.segments = [];        // [{ax, ay, bx, by, nx, ny}]: walls then the area's edges
    this.pins = [];
    this.pinRadius = 0.05;
    this.state = { touched: new Set(), knocked: new Set(), nextGate: 0 };
    this.pose = null;
    this.v = 0;
    this.omega = 0;
    this.poseAt = 0;
    this.frame = 0;
    this.frames = 0;
    this.active = true;
    this.w = 0;
    this.h = 0;
    this.image = null;
    this.observer = new ResizeObserver(() => this.#resize());
    this.observer.observe(canvas);
    this.#resize();
  }

  destroy() {
    this.observer.disconnect();
    cancelAnimationFrame(this.frame);
    this.frame = 0;
  }

  /** Render only while shown (a hidden view costs nothing). */
  setActive(active) {
    this.active = Boolean(active);
    if (this.active) { this.#resize(); this.requestDraw(); }
  }

  /** The course's geometry (GET /api/courses entry), or null: an open floor. */
  setCourse(course) {
    this.course = course && course.area ? course : null;
    this.segments = [];
    this.pins = [];
    const c = this.course;
    if (c) {
      const [x0, y0] = c.area.min;
      const [x1, y1] = c.area.max;
      const segs = [...(c.walls || []),
        [x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]];
      this.segments = segs.map(([ax, ay, bx, by]) => {
        const len = Math.hypot(bx - ax, by - ay) || 1;
        return { ax, ay, bx, by, nx: -(by - ay) / len, ny: (bx - ax) / len };
      });
      this.pins = (c.pins || []).map(([x, y]) => ({ x, y }));
      this.pinRadius = c.pin_radius || 0.05;
    }
    this.requestDraw();
  }

  /** {touched: [...], knocked: [...], nextGate} as course_view.viewState gives it. */
  setCourseState({ touched = [], knocked = [], nextGate = 0 } = {}) {
    this.state = { touched: new Set(touched), knocked: new Set(knocked), nextGate };
    this.requestDraw();
  }

  /** The robot's pose {x, y, theta} (m, rad) and velocities (m/s, rad/s). */
  setPose(pose, v = 0, omega = 0) {
    if (!pose || ![pose.x, pose.y, pose.theta].every(Number.isFinite)) return;
    const p = this.pose;
    const still = p && p.x === pose.x && p.y === pose.y && p.theta === pose.theta && !v && !omega && !this.v && !this.omega;
    this.pose = { x: pose.x, y: pose.y, theta: pose.theta };
    this.v = Number.isFinite(v) ? v : 0;
    this.omega = Number.isFinite(omega) ? omega : 0;
    this.poseAt = performance.now();
    if (!still) this.requestDraw();
  }

  requestDraw() {
    if (this.frame || !this.active) return;
    this.frame = requestAnimationFrame((now) => {
      this.frame = 0;
      if (now - (this.drawnAt || 0) < MIN_FRAME_MS) { this.requestDraw(); return; } // at most ~30 frames/s
      this.drawnAt = now;
      this.#draw();
    });
  }

  #resize() {
    const rect = this.canvas.getBoundingClientRect();
    if (!rect.width || !rect.height) return;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(16, Math.min(MAX_WIDTH_PX, Math.round(rect.width * dpr)));
    const h = Math.max(9, Math.round(w * rect.height / rect.width));
    if (w === this.w && h === this.h) return;
    this.w = w;
    this.h = h;
    this.canvas.width = w;
    this.canvas.height = h;
    this.image = this.ctx.createImageData(w, h);
    this.requestDraw();
  }

  /** The camera's pose now: the last pose moved on by v and omega, briefly. */
  #camera() {
    const p = this.pose || { x: 0, y: 0, theta: 0 };
    let { x, y, theta } = p;
    const dt = Math.min(EXTRAPOLATE_S, (performance.now() - this.poseAt) / 1000);
    if (this.pose && dt > 0 && (this.v || this.omega)) {
      if (Math.abs(this.omega) < 1e-6) {
        x += this.v * dt * Math.cos(theta);
        y += this.v * dt * Math.sin(theta);
      } else {
        const r = this.v / this.omega;
        const t1 = theta + this.omega * dt;
        x += r * (Math.sin(t1) - Math.sin(theta));
        y -= r * (Math.cos(t1) - Math.cos(theta));
        theta = t1;
      }
    }
    return {
      x: x + CAMERA_FORWARD_M * Math.cos(theta),
      y: y + CAMERA_FORWARD_M * Math.sin(theta),
      theta,
    };
  }

  #draw() {
    const { w, h, ctx } = this;
    if (!w || !h || !this.active) return;
    const cam = this.#camera();
    const f = (w / 2) / Math.tan(this.fov / 2);
    const horizon = h / 2;
    const cos = Math.cos(cam.theta);
    const sin = Math.sin(cam.theta);

    // Floor and sky, per pixel.
    const data = this.image.data;
    const gates = this.course ? (this.course.gates || []) : [];
    const next = gates[this.state.nextGate] || null;
    const startZone = this.course && this.course.start ? this.course.start.zone : null;
    const goal = this.course ? this.course.goal : null;
    for (let j = 0; j < h; j++) {
      const row = j * w * 4;
      const dy = j + 0.5 - horizon;
      if (dy <= 0) {
        const k = Math.min(1, Math.max(0, j / horizon));
        const r = SKY_TOP[0] + (SKY_HORIZON[0] - SKY_TOP[0]) * k;
        const g = SKY_TOP[1] + (SKY_HORIZON[1] - SKY_TOP[1]) * k;
        const b = SKY_TOP[2] + (SKY_HORIZON[2] - SKY_TOP[2]) * k;
        for (let i = 0; i < w; i++) {
          const o = row + i * 4;
          data[o] = r; data[o + 1] = g; data[o + 2] = b; data[o + 3] = 255;
        }
        continue;
      }
      const depth = (f * EYE_HEIGHT_M) / dy;            // perpendicular distance of this row
      const fog = Math.min(1, depth / FOG_M);
      const lineWidth = Math.max(0.015, depth * 1.2 / f); // about one pixel wide
      for (let i = 0; i < w; i++) {
        const lateral = -((i + 0.5 - w / 2) / f) * depth; // + = to the left
        const px = cam.x + depth * cos - lateral * sin;
        const py = cam.y + depth * sin + lateral * cos;
        let c = FLOOR;
        const gx = px - Math.round(px);
        const gy = py - Math.round(py);
        if (Math.abs(gx) < lineWidth || Math.abs(gy) < lineWidth) c = FLOOR_LINE;
        if (goal && inRect(goal, px, py)) c = mix(c, GOAL, 0.55);
        else if (startZone && inRect(startZone, px, py)) c = mix(c, START, 0.45);
        if (next && segmentDistance(px, py, next) < Math.max(0.04, lineWidth * 2)) c = GATE;
        const o = row + i * 4;
        data[o] = c[0] + (HAZE[0] - c[0]) * fog;
        data[o + 1] = c[1] + (HAZE[1] - c[1]) * fog;
        data[o + 2] = c[2] + (HAZE[2] - c[2]) * fog;
        data[o + 3] = 255;
      }
    }
    ctx.putImageData(this.image, 0, 0);

    // Walls and pins, column by column.
    const seenWalls = new Set();
    const seenPins = new Set();
    const r = this.pinRadius;
    for (let i = 0; i < w; i++) {
      const u = (i + 0.5 - w / 2) / f;
      const rayAngle = cam.theta - Math.atan(u);
      const dx = Math.cos(rayAngle);
      const dy = Math.sin(rayAngle);
      const cosOff = Math.cos(rayAngle - cam.theta);
      // the nearest wall along the ray
      let wallT = Infinity;
      let wallIndex = -1;
      for (let k = 0; k < this.segments.length; k++) {
        const t = raySegment(cam.x, cam.y, dx, dy, this.segments[k]);
        if (t < wallT) { wallT = t; wallIndex = k; }
      }
      const hits = [];
      if (wallIndex >= 0) {
        seenWalls.add(wallIndex);
        const s = this.segments[wallIndex];
        const facing = Math.abs(s.nx * dx + s.ny * dy); // 1: head-on
        hits.push({ depth: Math.max(NEAR_M, wallT * cosOff), kind: 'wall', shade: 0.55 + 0.45 * facing });
      }
      for (let k = 0; k < this.pins.length; k++) {
        const pin = this.pins[k];
        const t = rayCircle(cam.x, cam.y, dx, dy, pin.x, pin.y, r);
        if (t < wallT) {
          seenPins.add(k);
          hits.push({ depth: Math.max(NEAR_M, t * cosOff), kind: 'pin', index: k });
        }
      }
      hits.sort((a, b) => b.depth - a.depth); // far to near
      for (const hit of hits) this.#column(i, hit, f, horizon);
    }
    this.frames += 1;
    const d = this.canvas.dataset;
    d.visibleWalls = String(seenWalls.size);
    d.visiblePins = String(seenPins.size);
    d.frames = String(this.frames);

    // keep moving while the robot does (extrapolation), otherwise rest
    if (this.pose && (this.v || this.omega) && performance.now() - this.poseAt < EXTRAPOLATE_S * 1000) {
      this.requestDraw();
    }
  }

  #column(i, hit, f, horizon) {
    const { ctx } = this;
    const fog = Math.min(1, hit.depth / FOG_M);
    const project = (z) => horizon - (f * (z - EYE_HEIGHT_M)) / hit.depth;
    if (hit.kind === 'wall') {
      const top = project(WALL_HEIGHT_M);
      const bottom = project(0);
      const base = WALL.map((c) => c * hit.shade * (1 - 0.35 * Math.min(1, hit.depth / 8)));
      ctx.fillStyle = css(mix(base, HAZE, fog));
      ctx.fillRect(i, top, 1, bottom - top);
      // a dark skirting line and a light top edge give the walls their outline
      const px = Math.max(1, (f * 0.04) / hit.depth);
      ctx.fillStyle = css(mix([40, 40, 44], HAZE, fog));
      ctx.fillRect(i, bottom - px, 1, px);
      ctx.fillStyle = css(mix([250, 250, 249], HAZE, fog));
      ctx.fillRect(i, top, 1, Math.max(1, px * 0.5));
      return;
    }
    const knocked = this.state.knocked.has(hit.index);
    const touched = this.state.touched.has(hit.index);
    const height = knocked ? KNOCKED_HEIGHT_M : PIN_HEIGHT_M;
    const top = project(height);
    const bottom = project(0);
    const body = knocked ? [100, 116, 139] : touched ? [245, 158, 11] : [248, 250, 252];
    ctx.fillStyle = css(mix(body, HAZE, fog));
    ctx.fillRect(i, top, 1, bottom - top);
    if (!knocked) {
      const bandTop = project(height * 0.78);
      const bandBottom = project(height * 0.62);
      ctx.fillStyle = css(mix(touched ? [120, 53, 15] : [239, 68, 68], HAZE, fog));
      ctx.fillRect(i, bandTop, 1, bandBottom - bandTop);
    }
  }
}

// ------------------------------------------------------------ geometry

/** Distance along the ray (unit direction) to the segment, or Infinity. */
function raySegment(ox, oy, dx, dy, s) {
  const ex = s.bx - s.ax;
  const ey = s.by - s.ay;
  const denom = dx * ey - dy * ex;
  if (Math.abs(denom) < 1e-12) return Infinity;
  const qx = s.ax - ox;
  const qy = s.ay - oy;
  const t = (qx * ey - qy * ex) / denom;
  const u = (qx * dy - qy * dx) / denom;
  return t > 1e-6 && u >= -1e-9 && u <= 1 + 1e-9 ? t : Infinity;
}

/** Distance along the ray to the circle's near side, or Infinity. */
function rayCircle(ox, oy, dx, dy, cx, cy, r) {
  const qx = cx - ox;
  const qy = cy - oy;
  const along = qx * dx + qy * dy;
  const off2 = qx * qx + qy * qy - along * along;
  if (off2 > r * r) return Infinity;
  const t = along - Math.sqrt(r * r - off2);
  return t > 1e-6 ? t : Infinity;
}

function segmentDistance(px, py, g) {
  const [ax, ay, bx, by] = g;
  const ex = bx - ax;
  const ey = by - ay;
  const len2 = ex * ex + ey * ey || 1;
  const t = Math.max(0, Math.min(1, ((px - ax) * ex + (py - ay) * ey) / len2));
  return Math.hypot(px - (ax + t * ex), py - (ay + t * ey));
}

function inRect(r, x, y) {
  return x >= r.min[0] && x <= r.max[0] && y >= r.min[1] && y <= r.max[1];
}

function mix(a, b, k) {
  return [a[0] + (b[0] - a[0]) * k, a[1] + (b[1] - a[1]) * k, a[2] + (b[2] - a[2]) * k];
}

function css(c) {
  return `rgb(${Math.round(c[0])}, ${Math.round(c[1])}, ${Math.round(c[2])})`;
}
