// WristPilot console: the rig's course for the Live and Remote pages.
//
// CourseFeed keeps the course of one rig: its geometry (GET /api/rigs/{rig}/course,
// fetched again whenever the course's name in the rig's state changes) and its live
// per-pin state (the same request, polled at 2 Hz while the rig has a course and the
// page is visible: the state frames' short `course` summary has no per-pin state).
// CourseCard shows the summary beside the view (title, timer, pins touched, targets
// left, gates passed) and, on the Live page, a picker that switches the rig's course
// between trials (PUT /api/rigs/{rig}/course; a 409 while a trial runs is shown with
// the server's reason). TrialWatch follows the trial running on the rig (the views' REC,
// and a fresh trail at each trial's Start). Every string from the server goes in as text.

import { api, rigPath } from './api.js';
import { h, showError } from './dom.js';
import { DASH, clock, title as titleCase } from './format.js';

const POLL_MS = 500;

let catalogue = null; // Promise of GET /api/courses (the courses do not change while the server runs)

/** Every course with its geometry, by name (fetched once per page load). */
export function loadCatalogue({ fresh = false } = {}) {
  if (!catalogue || fresh) {
    catalogue = api('/api/courses').then((data) => {
      const byName = new Map();
      for (const c of (data && Array.isArray(data.courses) ? data.courses : [])) {
        if (c && typeof c.name === 'string') byName.set(c.name, c);
      }
      return byName;
    });
    catalogue.catch(() => { catalogue = null; });
  }
  return catalogue;
}

export class CourseFeed {
  /**
   * @param {string} rig
   * @param {{onCourse?: (detail: object|null) => void, onState?: (state: object|null, detail: object) => void,
   *          onError?: (err: Error) => void, intervalMs?: number}} handlers
   *   onCourse: the rig's course changed (detail = GET /api/rigs/{rig}/course, or null: none);
   *   onState: the course's live state (touched_pins, knocked_pins, next_gate, timer, ...).
   */
  constructor(rig, handlers = {}) {
    this.rig = rig;
    this.handlers = handlers;
    this.intervalMs = handlers.intervalMs || POLL_MS;
    this.name = undefined;     // the course's name as last fetched (null: none; undefined: not yet)
    this.active = true;        // poll: until the rig's state says it has no course
    this.timer = null;
    this.inflight = false;
    this.stopped = true;
    this.onVisible = () => { if (!document.hidden) this.refresh(); };
  }

  start() {
    this.stopped = false;
    document.addEventListener('visibilitychange', this.onVisible);
    this.refresh();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    document.removeEventListener('visibilitychange', this.onVisible);
  }

  /** The rig state's `course` summary (null without a course): a new name fetches now. */
  noteSummary(summary) {
    const name = summary && typeof summary.name === 'string' ? summary.name : null;
    this.active = name !== null;
    // Before the first answer, that answer decides; after it, a new name fetches now.
    if (name !== this.name && this.name !== undefined) this.refresh();
  }

  async refresh() {
    if (this.stopped || this.inflight) return;
    clearTimeout(this.timer);
    this.inflight = true;
    try {
      const detail = await api(rigPath(this.rig, '/course'));
      if (this.stopped) return;
      const course = detail && detail.course && typeof detail.course === 'object' ? detail.course : null;
      const name = course ? String(course.name) : null;
      if (name !== this.name) {
        this.name = name;
        this.handlers.onCourse?.(course ? detail : null);
      }
      this.active = course !== null;
      if (course) this.handlers.onState?.(detail.state || null, detail);
    } catch (err) {
      if (!this.stopped && err.status !== 401) this.handlers.onError?.(err);
    } finally {
      this.inflight = false;
      if (!this.stopped && this.active && !document.hidden) {
        this.timer = setTimeout(() => this.refresh(), this.intervalMs);
      }
    }
  }
}

/**
 * The trial running on a rig, for the views that show it (REC) and start the robot's
 * trail afresh at a trial's Start (the runner puts the robot on the course's start; the
 * previous trial's path meant nothing there), from the rig's state frames (`trial`:
 * null, or {id, number, participant, ...}).
 * onTrial(trial, started): called when the running trial changes (trial null: none runs);
 * started: a trial other than the last one seen began (not the one running at the first
 * frame: the page was opened during it).
 */
export class TrialWatch {
  constructor(onTrial) {
    this.onTrial = onTrial;
    this.id = undefined;       // the running trial's id (null: none; undefined: no frame yet)
    this.trial = null;
  }

  /** A state frame of the rig. */
  noteState(state) {
    if (!state || typeof state !== 'object' || !('trial' in state)) return;
    const running = state.trial && typeof state.trial === 'object' && state.trial.id != null
      ? state.trial : null;
    const id = running ? running.id : null;
    const changed = id !== this.id;
    const started = changed && id !== null && this.id !== undefined;
    this.id = id;
    this.trial = running;
    if (changed) this.onTrial(running, started);
  }
}

/** The live course state in the shape WorldView and FirstPersonView take. */
export function viewState(state) {
  if (!state) return { touched: [], knocked: [], nextGate: 0 };
  return {
    touched: Array.isArray(state.touched_pins) ? state.touched_pins : [],
    knocked: Array.isArray(state.knocked_pins) ? state.knocked_pins : [],
    nextGate: Number.isInteger(state.next_gate) ? state.next_gate : 0,
  };
}

export class CourseCard {
  /**
   * @param {{rig: string, picker?: boolean, notify?: (text: string, kind?: string) => void,
   *          onSwitched?: (answer: object) => void}} options
   */
  constructor({ rig, picker = false, notify = () => {}, onSwitched = null }) {
    this.rig = rig;
    this.notify = notify;
    this.onSwitched = onSwitched;
    this.course = null;   // geometry
    this.summary = null;
    this.el = {};
    const e = this.el;
    e.title = h('div', { className: 'cc-title', id: 'cc-title' }, 'No course');
    e.kind = h('span', { className: 'chip cc-scoring', hidden: true });
    e.timer = h('dd', { id: 'cc-timer', className: 'cc-timer' }, DASH);
    e.timerState = h('span', { className: 'fine', id: 'cc-timer-state' });
    e.pinsRow = h('div', { className: 'cc-row' }, h('dt', {}, 'Pins touched'), e.pins = h('dd', { id: 'cc-pins' }, DASH));
    e.targetsRow = h('div', { className: 'cc-row' }, h('dt', {}, 'Targets left'), e.targets = h('dd', { id: 'cc-targets' }, DASH));
    e.gatesRow = h('div', { className: 'cc-row' }, h('dt', {}, 'Gates passed'), e.gates = h('dd', { id: 'cc-gates' }, DASH));
    e.summary = h('dl', { className: 'cc-summary' },
      h('div', { className: 'cc-row' }, h('dt', {}, 'Timer'), e.timer), e.pinsRow, e.targetsRow, e.gatesRow);
    e.note = h('p', { className: 'fine cc-note' });
    e.error = h('p', { className: 'sx-error cc-error', id: 'cc-error', role: 'alert', hidden: true });
    const parts = [
      h('div', { className: 'card-head' }, h('div', { className: 'cc-head' }, h('h2', {}, 'Course'), e.title), e.kind),
      e.summary, e.note,
    ];
    if (picker) {
      e.select = h('select', { id: 'cc-select', 'aria-label': 'Switch the course (between trials)',
        title: 'Switch the course (between trials)' },
        h('option', { value: '' }, 'No course'));
      e.apply = h('button', { type: 'button', className: 'quiet cc-apply', id: 'cc-apply',
        onclick: () => this.#switch() }, 'Switch');
      parts.push(h('div', { className: 'cc-picker' },
        h('div', { className: 'cc-picker-row' }, e.select, e.apply)));
      loadCatalogue().then((byName) => {
        for (const c of byName.values()) {
          e.select.append(h('option', { value: c.name }, `${c.title || c.name} (${c.kind})`));
        }
        e.select.value = this.course ? this.course.name : '';
      }).catch((err) => { showError(this.el.error, `Course list not loaded: ${err.message}`); });
    }
    parts.push(e.error);
    this.root = h('section', { className: 'card course-card', id: 'course-card', 'aria-label': 'Course' }, parts);
    this.#render();
  }

  setCourse(course) {
    this.course = course || null;
    if (this.el.select && document.activeElement !== this.el.select) this.el.select.value = this.course ? this.course.name : '';
    this.#render();
  }

  /** The rig state's `course` summary. */
  setSummary(summary) {
    this.summary = summary || null;
    this.#render();
  }

  #render() {
    const e = this.el;
    const c = this.course;
    const s = this.summary;
    const name = (c && c.name) || (s && s.name) || '';
    e.title.textContent = c ? String(c.title || c.name) : (name ? titleCase(name) : 'No course');
    this.root.dataset.course = name;
    const kind = (c && c.kind) || (s && s.kind) || '';
    e.kind.hidden = !name;
    e.kind.textContent = s && s.scoring === 'manual' ? 'scored by hand' : 'auto scoring';
    e.kind.classList.toggle('manual', Boolean(s && s.scoring === 'manual'));
    e.summary.hidden = !name;
    const timer = s && s.timer;
    if (timer && Number.isFinite(timer.elapsed_s)) {
      e.timer.textContent = clock(timer.elapsed_s * 1000);
      e.timer.append(' ', e.timerState);
      e.timerState.textContent = s.finished ? 'finished' : timer.running ? 'running' : 'not started';
      e.timer.dataset.state = s.finished ? 'finished' : timer.running ? 'running' : 'idle';
      e.timer.dataset.elapsedS = String(timer.elapsed_s);
    } else {
      e.timer.textContent = DASH;
      e.timer.dataset.state = 'none';
    }
    const targets = kind === 'targets';
    e.pinsRow.hidden = targets;
    e.targetsRow.hidden = !targets;
    e.pins.textContent = s && Number.isFinite(s.pins_touched) ? String(s.pins_touched) : DASH;
    const nPins = c && Array.isArray(c.pins) ? c.pins.length : null;
    e.targets.textContent = s && Number.isFinite(s.targets_left)
      ? (nPins != null ? `${s.targets_left} of ${nPins}` : String(s.targets_left)) : DASH;
    const nGates = c && Array.isArray(c.gates) ? c.gates.length : 0;
    e.gatesRow.hidden = targets || !nGates;
    e.gates.textContent = s && Number.isFinite(s.gates_passed) ? `${s.gates_passed} of ${nGates}` : DASH;
    e.note.textContent = !name ? 'The rig has no course: the robot drives on an open floor.'
      : s && s.scoring === 'manual' ? 'A real robot: the course is drawn; pins are counted by hand.'
        : '';
    e.note.hidden = !e.note.textContent;
  }

  async #switch() {
    const e = this.el;
    const value = e.select.value || null;
    showError(this.el.error, '');
    e.apply.disabled = true;
    try {
      const answer = await api(rigPath(this.rig, '/course'), { method: 'PUT', body: { course: value } });
      const course = answer && answer.course ? answer.course : null;
      this.setCourse(course);
      const what = course ? (course.title || course.name) : 'no course';
      this.notify(course
        ? `Course switched to ${what}${answer.robot_reset ? '; the robot is on its start pose.' : ' (the robot was moving: it stays where it is).'}`
        : 'Course removed: the robot drives on an open floor.');
      this.onSwitched?.(answer);
    } catch (err) {
      if (err.status === 401) return;
      // 409: a trial runs on the rig; the server says which.
      showError(this.el.error, `Not switched: ${err.message}`);
      e.select.value = this.course ? this.course.name : '';
    } finally {
      e.apply.disabled = false;
    }
  }
}

/**
 * The course state at time `t` (s, trial clock) from a trial's telemetry events (those
 * with `course_event`): {touched, knocked, nextGate, passed, started, finished}.
 */
export function courseStateAt(events, t) {
  const touched = new Set();
  const knocked = new Set();
  let nextGate = 0;
  let started = false;
  let finished = false;
  for (const e of events) {
    if (!e || typeof e.course_event !== 'string' || !(e.t <= t)) continue;
    switch (e.course_event) {
      case 'pin_touched': touched.add(e.index); break;
      case 'pin_knocked': knocked.add(e.index); break;
      case 'gate_passed': nextGate = Math.max(nextGate, (e.index ?? nextGate) + 1); break;
      case 'left_start': started = true; break;
      case 'finished': finished = true; break;
      default: break;
    }
  }
  return { touched: [...touched], knocked: [...knocked], nextGate, started, finished };
}
