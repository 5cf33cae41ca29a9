// WristPilot console: the replay of a trial (opened from the run sheet's Replay button).
// A modal dialog with the trial's course (its geometry from GET /api/courses), the path
// the robot drove up to the slider's time, the robot at that time, v / omega / mode at
// that time, play / pause at 0.5x to 4x, and the trial's events (course events: left the
// start, pin touched or knocked, gate passed, goal; gestures) as marks on the slider and
// as a list to jump to. Data: GET /api/study/trials/{id}/telemetry (columns t, mode, v,
// omega, x, y, theta, roll, pitch at the control rate; events stamped with the trial's
// clock).
//
// For tests: the dialog (#replay) carries data-loaded, data-duration and data-events;
// its canvas (#rp-world) the WorldView's data-robot-x / -y and pin counts.

import { api } from './api.js';
import { h, fill } from './dom.js';
import { clock, degrees, num, secs, title } from './format.js';
import { WorldView } from './world.js';
import { loadCatalogue, courseStateAt } from './course_view.js';

const SPEEDS = [0.5, 1, 2, 4];

const EVENT_TEXT = {
  left_start: 'left the start zone',
  pin_touched: 'touched pin',
  pin_knocked: 'knocked pin',
  gate_passed: 'passed gate',
  gate_out_of_order: 'crossed gate out of order',
  reached_goal: 'reached the goal',
  finished: 'finished',
};

/** Opens the replay of `trial` (a run sheet's trial: id, number, interface, course). */
export function openReplay(trial, { notify = () => {} } = {}) {
  const view = new ReplayDialog(trial, notify);
  view.open();
  return view;
}

class ReplayDialog {
  constructor(trial, notify) {
    this.trial = trial;
    this.notify = notify;
    this.t = 0;
    this.duration = 0;
    this.playing = false;
    this.speed = 1;
    this.frame = 0;
    this.lastNow = 0;
    this.rows = null;     // {t, mode, v, omega, x, y, theta}: arrays
    this.path = [];       // decimated {x, y, t}
    this.events = [];
  }

  open() {
    const t = this.trial;
    this.el = {};
    const e = this.el;
    e.close = h('button', { type: 'button', className: 'quiet rp-close', id: 'rp-close', 'aria-label': 'Close the replay',
      onclick: () => this.close() }, 'Close');
    e.canvas = h('canvas', { id: 'rp-world', className: 'rp-canvas', 'aria-label': 'The course and the path driven up to the chosen time' });
    e.status = h('p', { className: 'fine rp-status', role: 'status' }, 'loading the telemetry…');
    e.play = h('button', { type: 'button', className: 'primary rp-play', id: 'rp-play', 'aria-pressed': 'false', disabled: true,
      onclick: () => this.#toggle() }, 'Play');
    e.speed = h('select', { id: 'rp-speed', 'aria-label': 'Playback speed',
      onchange: () => { this.speed = Number(e.speed.value) || 1; } },
    SPEEDS.map((s) => h('option', { value: String(s), selected: s === 1 }, `${s}×`)));
    e.time = h('output', { className: 'rp-time', id: 'rp-time', 'aria-live': 'off' }, '0:00.0 / 0:00.0');
    e.slider = h('input', { type: 'range', id: 'rp-slider', className: 'rp-slider', min: '0', max: '0', step: 'any', value: '0',
      disabled: true, 'aria-label': 'Replay time', oninput: () => { this.#pause(); this.#seek(Number(e.slider.value)); } });
    e.marks = h('div', { className: 'rp-marks', 'aria-hidden': 'true' });
    e.values = {
      v: h('b', { id: 'rp-v' }, '—'), omega: h('b', { id: 'rp-omega' }, '—'), mode: h('b', { id: 'rp-mode' }, '—'),
      pins: h('b', { id: 'rp-pins' }, '—'), gates: h('b', { id: 'rp-gates' }, '—'),
    };
    e.eventList = h('ol', { className: 'rp-events', id: 'rp-events', 'aria-label': 'Events: choose one to jump to it' });
    const heading = h('h2', { id: 'rp-title' }, `Replay · trial ${t.number}`,
      h('span', { className: 'rp-sub' }, ` · ${title(t.interface)} · ${title(t.course)}${t.attempt > 1 ? ` · attempt ${t.attempt}` : ''} · ${t.state}`));
    this.dialog = h('dialog', { className: 'replay', id: 'replay', 'aria-labelledby': 'rp-title',
      dataset: { loaded: 'false', trialId: String(t.id) } },
    h('div', { className: 'rp-head' }, heading, e.close),
    h('div', { className: 'rp-body' },
      h('div', { className: 'rp-stage' }, e.canvas),
      h('aside', { className: 'rp-side' },
        h('dl', { className: 'rp-values' },
          h('div', {}, h('dt', {}, 'v'), h('dd', {}, e.values.v, ' m/s')),
          h('div', {}, h('dt', {}, 'ω'), h('dd', {}, e.values.omega, ' rad/s')),
          h('div', {}, h('dt', {}, 'Mode'), h('dd', {}, e.values.mode)),
          h('div', {}, h('dt', {}, 'Pins touched'), h('dd', {}, e.values.pins)),
          h('div', {}, h('dt', {}, 'Gates passed'), h('dd', {}, e.values.gates))),
        h('h3', { className: 'rp-events-title' }, 'Events'),
        e.eventList)),
    h('div', { className: 'rp-controls' },
      e.play, e.speed,
      h('div', { className: 'rp-track' }, e.marks, e.slider),
      e.time),
    e.status);
    this.dialog.addEventListener('close', () => this.#teardown());
    // Another page of the console: the replay goes with the run sheet it came from.
    this.onHash = () => this.close();
    window.addEventListener('hashchange', this.onHash);
    this.dialog.addEventListener('cancel', () => this.#pause());
    document.body.append(this.dialog);
    this.dialog.showModal();
    this.world = new WorldView(e.canvas);
    this.#load();
  }

  close() {
    if (this.dialog && this.dialog.open) this.dialog.close();
    else this.#teardown();
  }

  #teardown() {
    window.removeEventListener('hashchange', this.onHash);
    this.#pause();
    this.world?.destroy();
    this.world = null;
    this.dialog?.remove();
  }

  async #load() {
    const e = this.el;
    let telemetry;
    let course = null;
    try {
      const [data, byName] = await Promise.all([
        api(`/api/study/trials/${this.trial.id}/telemetry`),
        loadCatalogue().catch(() => null),
      ]);
      telemetry = data;
      course = byName ? byName.get(this.trial.course) || null : null;
    } catch (err) {
      e.status.textContent = `Could not load the telemetry: ${err.message}`;
      e.status.classList.add('sx-error');
      return;
    }
    if (!this.world) return; // closed meanwhile
    const d = (telemetry && telemetry.data) || {};
    const n = Array.isArray(d.t) ? d.t.length : 0;
    this.world.setCourse(course);
    this.events = (Array.isArray(telemetry && telemetry.events) ? telemetry.events : [])
      .filter((ev) => ev && Number.isFinite(ev.t))
      .sort((a, b) => a.t - b.t);
    this.dialog.dataset.events = String(this.events.length);
    if (!n) {
      e.status.textContent = 'No telemetry was recorded for this trial (e.g. it was imported, or ended at once).';
      this.dialog.dataset.loaded = 'true';
      this.dialog.dataset.duration = '0';
      return;
    }
    const col = (name) => (Array.isArray(d[name]) && d[name].length === n ? d[name] : new Array(n).fill(0));
    this.rows = { t: col('t'), mode: col('mode'), v: col('v'), omega: col('omega'), x: col('x'), y: col('y'), theta: col('theta') };
    const r = this.rows;
    let last = null;
    for (let i = 0; i < n; i++) {
      const p = { x: r.x[i], y: r.y[i], t: r.t[i] };
      if (!last || Math.hypot(p.x - last.x, p.y - last.y) >= 0.01) { this.path.push(p); last = p; }
    }
    this.t0 = r.t[0];
    this.duration = Math.max(0, r.t[n - 1] - this.t0);
    e.slider.max = String(this.duration);
    e.slider.disabled = false;
    e.play.disabled = false;
    this.#drawMarks();
    const notes = [];
    if (!course) notes.push(`the course “${this.trial.course}” is not in the catalogue: drawn without it`);
    const courseEvents = this.events.filter((ev) => typeof ev.course_event === 'string').length;
    if (course && !courseEvents) notes.push('no course events were recorded (a real robot, or a course other than the rig\'s)');
    e.status.textContent = notes.join('; ');
    this.dialog.dataset.loaded = 'true';
    this.dialog.dataset.duration = this.duration.toFixed(3);
    this.#seek(0);
  }

  #drawMarks() {
    const { marks, eventList } = this.el;
    fill(marks);
    fill(eventList);
    const span = this.duration || 1;
    this.events.forEach((ev) => {
      const at = Math.max(0, Math.min(span, ev.t - this.t0));
      const kind = typeof ev.course_event === 'string' ? ev.course_event : ev.gesture ? 'gesture' : 'event';
      const text = eventText(ev);
      marks.append(h('span', { className: `rp-mark kind-${kind}`, title: `${clock(at * 1000)} ${text}`,
        style: `left: ${(100 * at / span).toFixed(3)}%`, dataset: { kind, t: at.toFixed(3) } }));
      eventList.append(h('li', {}, h('button', { type: 'button', className: `rp-event kind-${kind}`,
        onclick: () => { this.#pause(); this.#seek(at); } },
      h('span', { className: 'rp-event-time' }, clock(at * 1000)), ' ', text)));
    });
    if (!this.events.length) eventList.append(h('li', { className: 'fine' }, 'none recorded'));
  }

  /** Index of the last row at or before trial time `t` (relative to the first row). */
  #index(t) {
    const times = this.rows.t;
    const target = t + this.t0;
    let lo = 0;
    let hi = times.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (times[mid] <= target) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  #seek(t) {
    if (!this.rows || !this.world) return;
    this.t = Math.max(0, Math.min(this.duration, t));
    const r = this.rows;
    const i = this.#index(this.t);
    const j = Math.min(i + 1, r.t.length - 1);
    const span = r.t[j] - r.t[i];
    const k = span > 0 ? Math.max(0, Math.min(1, (this.t + this.t0 - r.t[i]) / span)) : 0;
    const lerp = (a, b) => a + (b - a) * k;
    let dth = r.theta[j] - r.theta[i];
    dth = Math.atan2(Math.sin(dth), Math.cos(dth));
    const pose = { x: lerp(r.x[i], r.x[j]), y: lerp(r.y[i], r.y[j]), theta: r.theta[i] + dth * k };
    const target = this.t + this.t0;
    const upTo = [];
    for (const p of this.path) { if (p.t <= target) upTo.push(p); else break; }
    upTo.push(pose);
    this.world.setTrail(upTo);
    const mode = r.mode[i] >= 0.5 ? 'teleoperated' : 'autonomous';
    this.world.update({ pose, v: r.v[i], mode, record: false });
    const state = courseStateAt(this.events, target);
    this.world.setCourseState(state);

    const e = this.el;
    e.slider.value = String(this.t);
    e.slider.setAttribute('aria-valuetext', `${secs(this.t)} of ${secs(this.duration)}`);
    e.time.textContent = `${clock(this.t * 1000)} / ${clock(this.duration * 1000)}`;
    e.values.v.textContent = num(r.v[i], 2);
    e.values.omega.textContent = num(r.omega[i], 2);
    e.values.omega.title = `${num(degrees(r.omega[i]), 1)} °/s`;
    e.values.mode.textContent = mode === 'teleoperated' ? 'Teleoperated' : 'Autonomous';
    e.values.mode.dataset.mode = mode;
    const course = this.world.course;
    e.values.pins.textContent = course && course.kind === 'targets'
      ? `${state.knocked.length} of ${(course.pins || []).length} knocked` : String(state.touched.length);
    const gates = course ? (course.gates || []).length : 0;
    e.values.gates.textContent = gates ? `${state.nextGate} of ${gates}` : '—';
    this.dialog.dataset.t = this.t.toFixed(3);
  }

  #toggle() {
    if (this.playing) this.#pause();
    else this.#play();
  }

  #play() {
    if (!this.rows) return;
    if (this.t >= this.duration - 1e-6) this.#seek(0);
    this.playing = true;
    this.el.play.textContent = 'Pause';
    this.el.play.setAttribute('aria-pressed', 'true');
    this.lastNow = performance.now();
    const step = (now) => {
      if (!this.playing) return;
      const dt = Math.min(0.25, (now - this.lastNow) / 1000);
      this.lastNow = now;
      this.#seek(this.t + dt * this.speed);
      if (this.t >= this.duration) { this.#pause(); return; }
      this.frame = requestAnimationFrame(step);
    };
    this.frame = requestAnimationFrame(step);
  }

  #pause() {
    this.playing = false;
    cancelAnimationFrame(this.frame);
    this.frame = 0;
    if (this.el && this.el.play) {
      this.el.play.textContent = 'Play';
      this.el.play.setAttribute('aria-pressed', 'false');
    }
  }
}

function eventText(ev) {
  if (typeof ev.course_event === 'string') {
    const base = EVENT_TEXT[ev.course_event] || ev.course_event.replace(/_/g, ' ');
    if (ev.course_event === 'finished' && Number.isFinite(ev.travel_time_s)) return `${base}: ${secs(ev.travel_time_s, 2)}`;
    return Number.isInteger(ev.index) ? `${base} ${ev.index + 1}` : base;
  }
  if (ev.gesture) {
    const refused = ev.refused ? ` (refused: ${ev.refused})` : '';
    return `gesture ${ev.gesture}${ev.mode ? ` → ${ev.mode}` : ''}${refused}`;
  }
  return 'event';
}
