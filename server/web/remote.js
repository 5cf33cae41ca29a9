// WristPilot console, "Remote" page (#/remote): the study's remote-control baseline, for
// a tablet or a laptop at the desk. Take control claims the rig over the console socket
// ({"type": "remote_claim"}: the rig's watch is disconnected and kept out, the rig goes
// Teleoperated); from then on a {"type": "remote", forward, turn, held} frame goes out
// 25 times a second until Give back ({"type": "remote_release"}) or the page closes.
//
// Three ways to steer, added together (each -1..1; turn +1 = left):
//   - the on-screen joystick (touch, pen or mouse; it springs back to the centre);
//   - the keyboard: arrow keys or W A S D (60 % forward, 45 % turn; with Shift full);
//   - a gamepad through the Gamepad API: the left stick.
// The dead man: the robot moves only while the operator actively holds one of
//   - the big HOLD TO DRIVE button (pointer down on it = held; a second finger or the
//     mouse steers with the joystick meanwhile);
//   - a key: Space, or any drive key (a held arrow key both steers and holds);
//   - on a gamepad, button A (buttons[0]) or the right trigger (buttons[7]).
// Pointer up or cancel, key up, the window losing focus or being hidden, and the
// gamepad going away all send held = false at once (a gamepad's button must then be
// released and pressed again). The server arms the remote only if the stick is centred
// when the dead man is pressed; a drive key that is itself the dead man therefore sends
// one centred frame first (the key's step is then ramped by the acceleration limits).
//
// The views: the top-down course (world.js) and the robot's-eye view rendered from the
// simulated world (first_person.js). While a trial of a building course runs on the rig
// (GET /api/study/rigs/{rig}/running), only the robot's-eye view is shown, as the
// original study's remote operator saw only the robot's camera.
//
// For tests: the page's root carries data-claimed, data-held, data-forward, data-turn,
// data-frames (sent), data-gamepad, data-view and data-building-trial.

import { api, rigPath } from './api.js';
import { LiveSocket } from './socket.js';
import { gaugesMarkup, VelocityGauges } from './gauges.js';
import { WorldView } from './world.js';
import { FirstPersonView } from './first_person.js';
import { Joystick } from './joystick.js';
import { CourseFeed, CourseCard, TrialWatch, viewState, loadCatalogue } from './course_view.js';
import { guardRelease, releaseGuarded } from './estop_guard.js';
import { q, qa, showError } from './dom.js';
import { finite, fixed } from './format.js';

const SEND_MS = 40;              // 25 Hz while claimed
const PAD_DEAD_ZONE = 0.12;      // of the stick's travel: a stick at rest is not at 0
const PAD_TRIGGER = 0.5;
const KEY_FORWARD = 0.6;
const KEY_TURN = 0.45;
const DRIVE_KEYS = {
  ArrowUp: 'up', KeyW: 'up', ArrowDown: 'down', KeyS: 'down',
  ArrowLeft: 'left', KeyA: 'left', ArrowRight: 'right', KeyD: 'right',
};
const HOLD_KEY = 'Space';

const TEMPLATE = `
  <div class="remote not-live" data-claimed="false" data-held="false" data-view="both">
    <section class="rm-views" aria-label="Views">
      <div class="rm-view-bar">
        <div class="segmented rm-view-pick" role="group" aria-label="Views shown">
          <button type="button" data-view="topdown" aria-pressed="false">Top-down</button>
          <button type="button" data-view="eye" aria-pressed="false">Robot's eye</button>
          <button type="button" data-view="both" aria-pressed="true">Both</button>
        </div>
        <span class="rm-view-note" id="rm-view-note" role="status"></span>
      </div>
      <div class="rm-view rm-topdown" id="rm-topdown">
        <canvas class="rm-canvas" id="rm-world" aria-label="Top-down view of the course and the robot"></canvas>
      </div>
      <div class="rm-view rm-eye" id="rm-eye-pane">
        <canvas class="rm-canvas" id="rm-eye" aria-label="Robot's-eye view, rendered from the simulated world"></canvas>
        <span class="rm-eye-label" aria-hidden="true">robot's eye · simulated</span>
      </div>
    </section>

    <section class="rm-drive" aria-label="Drive">
      <button type="button" id="rm-hold" class="rm-hold" aria-pressed="false" disabled
              aria-describedby="rm-hold-help">
        <span class="rm-hold-title">HOLD TO DRIVE</span>
        <span class="rm-hold-sub" id="rm-hold-help">press and keep holding · or hold Space</span>
      </button>
      <div class="rm-inputs">
        <p class="rm-drive-state" id="rm-drive-state" role="status">Take control to drive.</p>
        <dl class="rm-input-list">
          <dt>Keyboard</dt><dd>hold <kbd>↑</kbd><kbd>↓</kbd><kbd>←</kbd><kbd>→</kbd> or <kbd>WASD</kbd> (a held key also holds); <kbd>Shift</kbd>: full speed</dd>
          <dt>Gamepad</dt><dd><span id="rm-gamepad">none: connect one, press a button</span></dd>
          <dt>Command</dt><dd class="rm-command">forward <b id="rm-forward">0.00</b> · turn <b id="rm-turn">0.00</b></dd>
        </dl>
      </div>
      <div class="rm-joystick-slot" id="rm-joystick"></div>
    </section>

    <aside class="side rm-side">
      <button id="rm-estop" type="button" class="estop" title="Stop the robot now (Esc)"
              data-sub="stop the robot · Esc">E-STOP</button>
      <div class="side-scroll">
        <section class="card rm-control" aria-label="Remote control">
          <div class="card-head">
            <h2>Remote control</h2>
            <span class="chip" id="rm-claim-chip" hidden>in control</span>
          </div>
          <p class="rm-control-state" id="rm-control-state">Not in control.</p>
          <div class="rm-control-buttons">
            <button type="button" class="primary" id="rm-claim">Take control</button>
            <button type="button" class="quiet" id="rm-release" disabled>Give back</button>
          </div>
          <p class="fine" id="rm-claim-help">Taking control disconnects the rig's watch until you give it back.</p>
          <p class="sx-error" id="rm-error" role="alert" hidden></p>
        </section>

${gaugesMarkup('rm-', '<p class="fine rm-mode">Mode <b id="rm-mode">—</b> · input <b id="rm-input">—</b></p>')}

        <div data-role="course-slot"></div>
      </div>
    </aside>
  </div>`;

export class RemotePage {
  /** @param {{rig: string, token: string, initialState?: object, notify: Function,
   *           setLive: Function, setEstop: Function, signOut: Function}} ctx */
  constructor(ctx) {
    this.ctx = ctx;
    this.rig = ctx.rig;
    this.state = null;
    this.claimed = false;
    this.claiming = false;
    this.link = 'connecting';       // the console socket: connecting | live | reconnecting
    this.keys = new Set();          // codes of the drive keys and Space held down
    this.shift = false;
    this.holdPointers = new Set();  // pointers pressing HOLD TO DRIVE
    this.joy = { forward: 0, turn: 0, active: false };
    this.pad = { connected: false, id: '', index: -1, forward: 0, turn: 0, held: false, latched: true };
    this.wasHeld = false;
    this.frames = 0;
    this.viewChoice = 'both';
    this.buildingTrial = null;      // the running trial when it is on a building course
    this.courseKinds = new Map();
    this.timers = [];
    this.listeners = [];
    this.busy = new Set();
  }

  mount(el) {
    el.innerHTML = TEMPLATE;
    this.root = el.firstElementChild;
    this.gauges = new VelocityGauges(el, 'rm-');
    this.el = {
      hold: q('#rm-hold', el), driveState: q('#rm-drive-state', el), gamepad: q('#rm-gamepad', el),
      forward: q('#rm-forward', el), turn: q('#rm-turn', el),
      claim: q('#rm-claim', el), release: q('#rm-release', el), chip: q('#rm-claim-chip', el),
      controlState: q('#rm-control-state', el), error: q('#rm-error', el), estop: q('#rm-estop', el),
      mode: q('#rm-mode', el), input: q('#rm-input', el),
      topdown: q('#rm-topdown', el), eyePane: q('#rm-eye-pane', el), viewNote: q('#rm-view-note', el),
      viewButtons: qa('.rm-view-pick button', el),
    };

    this.world = new WorldView(q('#rm-world', el));
    this.eye = new FirstPersonView(q('#rm-eye', el));
    this.joystick = new Joystick(q('#rm-joystick', el), { onChange: (value) => { this.joy = value; this.#showCommand(); } });
    this.courseCard = new CourseCard({ rig: this.rig, picker: false, notify: this.ctx.notify });
    q('[data-role="course-slot"]', el).replaceWith(this.courseCard.root);
    this.courseFeed = new CourseFeed(this.rig, {
      onCourse: (detail) => {
        const course = detail ? detail.course : null;
        this.world.setCourse(course, detail ? detail.robot : null);
        this.eye.setCourse(course);
        this.courseCard.setCourse(course);
      },
      onState: (state) => {
        const s = viewState(state);
        this.world.setCourseState(s);
        this.eye.setCourseState(s);
      },
    });

    // The dead-man button: held while a pointer presses it.
    const hold = this.el.hold;
    const press = (e) => {
      if (e.pointerType === 'mouse' && e.button !== 0) return;
      if (!this.claimed) return;
      e.preventDefault();
      this.holdPointers.add(e.pointerId);
      try { hold.setPointerCapture(e.pointerId); } catch { /* synthetic events */ }
      this.#inputChanged();
    };
    const lift = (e) => {
      if (!this.holdPointers.delete(e.pointerId)) return;
      this.#inputChanged();
    };
    this.#on(hold, 'pointerdown', press);
    this.#on(hold, 'pointerup', lift);
    this.#on(hold, 'pointercancel', lift);
    this.#on(hold, 'lostpointercapture', lift);
    this.#on(hold, 'contextmenu', (e) => e.preventDefault());
    this.#on(hold, 'click', (e) => e.preventDefault());

    this.#on(window, 'keydown', (e) => this.#key(e, true));
    this.#on(window, 'keyup', (e) => this.#key(e, false));
    this.#on(window, 'blur', () => this.#letGo('the window lost focus'));
    this.#on(document, 'visibilitychange', () => { if (document.hidden) this.#letGo('the page was hidden'); });
    this.#on(window, 'gamepaddisconnected', () => {
      this.#padGone();
      this.#inputChanged();
    });

    this.#on(this.el.claim, 'click', () => this.#claim());
    this.#on(this.el.release, 'click', () => this.#release());
    this.#on(this.el.estop, 'click', () => this.#postEstop(!(this.state && this.state.estop)));
    for (const b of this.el.viewButtons) this.#on(b, 'click', () => { this.viewChoice = b.dataset.view; this.#showViews(); });

    this.trials = new TrialWatch((trial, started) => {
      // The runner put the robot on the course's start: the old path means nothing there.
      if (started) this.world.clearTrail();
      this.#runningTrial(trial);
    });
    this.socket = new LiveSocket(this.rig, this.ctx.token, {
      onState: (s) => this.#apply(s),
      onStatus: (status, detail) => {
        this.ctx.setLive(status, detail);
        this.root.classList.toggle('not-live', status !== 'live');
        this.link = status;
        this.root.dataset.server = status === 'live' ? 'live' : status === 'connecting' ? 'connecting' : 'unreachable';
        this.#showControl();
      },
      onMessage: (msg) => this.#message(msg),
      onError: (msg) => this.#serverError(msg),
      onClose: () => this.#lostSocket(),
      onUnauthorized: () => this.ctx.signOut('Signed out: the server no longer accepts this sign-in (a wrong or changed admin token, or the account\'s password changed).'),
    });
    this.socket.start();
    this.courseFeed.start();
    loadCatalogue().then((byName) => {
      for (const c of byName.values()) this.courseKinds.set(c.name, c.kind);
      this.#runningTrial(this.trials ? this.trials.trial : null);  // its course's kind is known now
    }).catch(() => {});
    if (this.ctx.initialState) this.#apply(this.ctx.initialState);
    this.timers.push(setInterval(() => this.#tick(), SEND_MS));
    this.#showViews();
    this.#showControl();
    this.#showCommand();
  }

  unmount() {
    if (this.claimed || this.claiming) {
      this.socket?.send({ type: 'remote', forward: 0, turn: 0, held: false });
      this.socket?.send({ type: 'remote_release' });
    }
    this.claimed = false;
    for (const t of this.timers) clearInterval(t);
    for (const [target, type, fn] of this.listeners) target.removeEventListener(type, fn);
    this.listeners = [];
    this.socket?.stop();
    this.courseFeed?.stop();
    this.world?.destroy();
    this.eye?.destroy();
    this.joystick?.destroy();
    this.ctx.setEstop(false);
  }

  #on(target, type, fn) {
    target.addEventListener(type, fn);
    this.listeners.push([target, type, fn]);
  }

  // ------------------------------------------------------------ inputs

  #key(e, down) {
    const code = e.code;
    const drive = code in DRIVE_KEYS;
    if (down && code === 'Escape' && !e.repeat) {
      if (this.state && !this.state.estop) this.#postEstop(true);
      return;
    }
    if (!drive && code !== HOLD_KEY) {
      if (e.key === 'Shift') { this.shift = down; this.#showCommand(); }
      return;
    }
    const t = e.target;
    if (down && t && (t.isContentEditable || ['INPUT', 'TEXTAREA', 'SELECT'].includes(t.tagName))) return;
    // Our keys never scroll the page or press a focused button.
    e.preventDefault();
    this.shift = e.shiftKey;
    if (down) {
      // Auto-repeat of a key already down; or of one held since before the claim or a
      // lost focus, which must be let go and pressed again to count.
      if (this.keys.has(code) || e.repeat) return;
      this.keys.add(code);
    } else if (!this.keys.delete(code)) {
      return;
    }
    this.#inputChanged();
  }

  /** Every input lets go at once (focus lost, page hidden). */
  #letGo(why) {
    const wasHeld = this.#command().held;
    this.keys.clear();
    this.shift = false;
    for (const id of this.holdPointers) {
      try { this.el.hold.releasePointerCapture(id); } catch { /* gone */ }
    }
    this.holdPointers.clear();
    this.joystick.release();
    this.pad.latched = true; // the gamepad's button must be released and pressed again
    this.pad.held = false;
    this.#inputChanged();
    if (wasHeld && this.claimed) {
      showError(this.el.error, `Dead man released: ${why}. Hold again to drive.`);
      this.letGoShown = true;
    }
  }

  #padGone() {
    this.pad = { connected: false, id: '', index: -1, forward: 0, turn: 0, held: false, latched: true };
  }

  #pollGamepad() {
    let pads = [];
    try { pads = navigator.getGamepads ? [...(navigator.getGamepads() || [])] : []; } catch { pads = []; }
    const pad = pads.find((p) => p && p.connected !== false) || null;
    const before = this.pad;
    if (!pad) {
      if (before.connected) {
        const wasHeld = before.held;
        this.#padGone();
        if (wasHeld) this.#inputChanged();
        this.#showGamepad();
      }
      return;
    }
    const fresh = !before.connected || before.index !== pad.index || before.id !== pad.id;
    const axis = (i) => (Number.isFinite(pad.axes[i]) ? pad.axes[i] : 0);
    let x = axis(0);
    let y = axis(1);
    const r = Math.hypot(x, y);
    if (r < PAD_DEAD_ZONE) { x = 0; y = 0; } else {
      const k = Math.min(1, (r - PAD_DEAD_ZONE) / (1 - PAD_DEAD_ZONE)) / r;
      x *= k; y *= k;
    }
    const button = (i) => {
      const b = pad.buttons && pad.buttons[i];
      if (!b) return false;
      return typeof b === 'object' ? Boolean(b.pressed) || b.value > PAD_TRIGGER : b > PAD_TRIGGER;
    };
    const pressed = button(0) || button(7);
    let latched = fresh ? true : before.latched;
    if (latched && !pressed) latched = false;
    const held = pressed && !latched;
    this.pad = { connected: true, id: String(pad.id || 'gamepad'), index: pad.index, forward: -y, turn: -x, held, latched };
    if (fresh) this.#showGamepad();
    if (held !== before.held) this.#inputChanged();
    else this.#showCommand();
  }

  /** The operator's command now: axes summed over the inputs, and the dead man. */
  #command() {
    const k = this.keys;
    const has = (dir) => [...k].some((c) => DRIVE_KEYS[c] === dir);
    const scaleF = this.shift ? 1 : KEY_FORWARD;
    const scaleT = this.shift ? 1 : KEY_TURN;
    const kf = ((has('up') ? 1 : 0) - (has('down') ? 1 : 0)) * scaleF;
    const kt = ((has('left') ? 1 : 0) - (has('right') ? 1 : 0)) * scaleT;
    const clamp = (x) => Math.max(-1, Math.min(1, x));
    const forward = clamp(kf + this.joy.forward + this.pad.forward);
    const turn = clamp(kt + this.joy.turn + this.pad.turn);
    const driveKey = [...k].some((c) => c in DRIVE_KEYS);
    const sources = [];
    if (this.holdPointers.size) sources.push('button');
    if (k.has(HOLD_KEY)) sources.push('space');
    if (driveKey) sources.push('keys');
    if (this.pad.held) sources.push('gamepad');
    return { forward: round3(forward), turn: round3(turn), held: sources.length > 0, sources };
  }

  /** Something the operator did: a held change goes out now, the rest with the next tick. */
  #inputChanged() {
    const held = this.#command().held;
    if (held && this.letGoShown) { this.letGoShown = false; showError(this.el.error, ''); }
    if (held !== this.wasHeld) this.#send();
    this.#showCommand();
  }

  #tick() {
    this.#pollGamepad();
    if (this.claimed) this.#send();
  }

  #send() {
    const c = this.#command();
    if (!this.claimed) {
      this.wasHeld = false;
      return;
    }
    const othersCentred = Math.abs(this.joy.forward) <= 0.08 && Math.abs(this.joy.turn) <= 0.08
      && Math.abs(this.pad.forward) <= 0.08 && Math.abs(this.pad.turn) <= 0.08;
    if (c.held && !this.wasHeld && c.sources.length === 1 && c.sources[0] === 'keys' && othersCentred) {
      // A drive key is the dead man: press with the stick centred, then steer.
      this.#frame(0, 0, true);
    }
    this.#frame(c.forward, c.turn, c.held);
    this.wasHeld = c.held;
  }

  #frame(forward, turn, held) {
    if (this.socket.send({ type: 'remote', forward, turn, held })) {
      this.frames += 1;
      this.root.dataset.frames = String(this.frames);
    }
  }

  // ------------------------------------------------------------ claiming

  #claim() {
    showError(this.el.error, '');
    if (!this.socket.open) {
      showError(this.el.error, 'Not connected to the server yet: wait for "live", then try again.');
      return;
    }
    this.claiming = true;
    this.socket.send({ type: 'remote_claim' });
    this.#showControl();
  }

  #release() {
    if (this.claimed) {
      this.socket.send({ type: 'remote', forward: 0, turn: 0, held: false });
      this.socket.send({ type: 'remote_release' });
    }
    this.#setClaimed(false);
  }

  #setClaimed(claimed) {
    this.claimed = claimed;
    this.claiming = false;
    // Every input starts afresh: nothing held from before counts.
    this.keys.clear();
    this.holdPointers.clear();
    this.joystick.release();
    this.pad.latched = true;
    this.pad.held = false;
    this.wasHeld = false;
    this.#showControl();
    this.#showCommand();
  }

  #message(msg) {
    if (msg.type === 'remote' && typeof msg.claimed === 'boolean') {
      if (msg.claimed && !this.claimed) {
        this.#setClaimed(true);
        showError(this.el.error, '');
      } else if (!msg.claimed && this.claimed) {
        this.#setClaimed(false);
      }
    }
  }

  #serverError(msg) {
    const text = String(msg.detail || msg.code || 'server error');
    if (this.claiming || msg.code === 'rig_busy') {
      this.claiming = false;
      showError(this.el.error, msg.code === 'rig_busy' ? `Rig busy: ${text}` : text);
      this.#showControl();
      return;
    }
    showError(this.el.error, text);
  }

  #lostSocket() {
    this.link = 'reconnecting';  // before anything redraws: the last state is old news now
    if (this.claimed || this.claiming) {
      this.#setClaimed(false);
      showError(this.el.error, 'The connection to the server dropped: the robot stopped. Take control again when it is back.');
    }
  }

  // ------------------------------------------------------------ state

  #apply(s) {
    if (!s || typeof s !== 'object') return;
    this.state = { ...(this.state || {}), ...s };
    const st = this.state;
    this.gauges.show(st);
    const v = finite(st.v);
    const w = finite(st.omega);
    const mode = st.mode === 'teleoperated' ? 'teleoperated' : 'autonomous';
    this.el.mode.textContent = mode === 'teleoperated' ? 'Teleoperated' : 'Autonomous';
    this.el.input.textContent = st.input === 'remote' ? 'remote control' : 'watch';
    const engaged = st.estop === true;
    this.el.estop.classList.toggle('engaged', engaged);
    this.el.estop.textContent = engaged ? 'Release E-STOP' : 'E-STOP';
    this.el.estop.dataset.sub = engaged ? 'robot held at zero · tap to release' : 'stop the robot · Esc';
    this.el.estop.setAttribute('aria-pressed', String(engaged));
    this.ctx.setEstop(engaged);
    this.world.update({ pose: st.pose, v, mode, estop: engaged });
    this.eye.setPose(st.pose, v, w);
    if ('course' in s) {
      this.courseFeed.noteSummary(st.course);
      this.courseCard.setSummary(st.course);
    }
    this.trials?.noteState(s);  // after the pose: a trial's first frame has the robot at its start
    this.#showControl();
    this.#showCommand();
  }

  #showControl() {
    const st = this.state || {};
    const remote = st.remote || null;
    const e = this.el;
    const live = this.link === 'live';
    e.claim.disabled = this.claimed || this.claiming || !live;
    e.claim.textContent = this.claiming ? 'Taking control…' : 'Take control';
    e.release.disabled = !this.claimed;
    e.hold.disabled = !this.claimed;
    e.chip.hidden = !this.claimed;
    this.root.dataset.claimed = String(this.claimed);
    let text;
    // Without the socket the last state is old news: who drove then says nothing now.
    if (!live) {
      text = this.link === 'connecting' ? 'Connecting to the server…'
        : 'Server unreachable: the robot is not driven from here; reconnecting…';
    } else if (this.claimed) {
      text = st.estop ? 'In control, but the E-STOP is engaged: the robot stays still.'
        : 'In control: hold to drive.';
    } else if (remote) {
      text = 'Another console drives this rig by remote control.';
    } else if (st.watch && st.watch.connected) {
      text = 'Not in control: a watch drives this rig. Taking control disconnects it.';
    } else {
      text = 'Not in control.';
    }
    e.controlState.textContent = text;
  }

  #showCommand() {
    const c = this.#command();
    const st = this.state || {};
    const remote = st.remote || {};
    const e = this.el;
    e.forward.textContent = fixed(c.forward, 2);
    e.turn.textContent = fixed(c.turn, 2);
    const held = this.claimed && c.held;
    e.hold.classList.toggle('held', held);
    e.hold.setAttribute('aria-pressed', String(held));
    e.hold.dataset.armed = String(Boolean(remote.armed));
    this.root.dataset.held = String(held);
    this.root.dataset.forward = String(c.forward);
    this.root.dataset.turn = String(c.turn);
    let text;
    if (!this.claimed) text = 'Take control to drive.';
    else if (!held) text = 'Not held: the robot stands still.';
    else if (remote.held && !remote.armed) text = 'Held, not armed: centre the stick (let go of it) to arm.';
    else text = `Held (${c.sources.join(' + ')}): driving.`;
    e.driveState.textContent = text;
    e.driveState.dataset.state = !this.claimed ? 'off' : !held ? 'idle' : (remote.held && !remote.armed) ? 'unarmed' : 'driving';
  }

  #showGamepad() {
    const p = this.pad;
    this.root.dataset.gamepad = p.connected ? 'connected' : 'none';
    this.el.gamepad.textContent = p.connected
      ? `${p.id.slice(0, 40)}: left stick; hold A or the right trigger`
      : 'none: connect one, press a button';
  }

  // ------------------------------------------------------------ views

  #runningTrial(trial) {
    const kind = trial ? (this.courseKinds.get(trial.course) || trial.course) : null;
    this.buildingTrial = trial && kind === 'building' ? trial : null;
    this.#showViews();
  }

  #showViews() {
    const forced = Boolean(this.buildingTrial);
    const view = forced ? 'eye' : this.viewChoice;
    this.root.dataset.view = view;
    this.root.dataset.buildingTrial = String(forced);
    this.el.topdown.hidden = view === 'eye';
    this.el.eyePane.hidden = view === 'topdown';
    for (const b of this.el.viewButtons) {
      b.setAttribute('aria-pressed', String(b.dataset.view === view));
      b.disabled = forced;
    }
    this.el.viewNote.textContent = forced
      ? `A building trial runs (trial ${this.buildingTrial.number}): only the robot's eye is shown, as in the original study.`
      : '';
    this.eye.setActive(view !== 'topdown');
  }

  // ------------------------------------------------------------ E-STOP

  async #postEstop(engaged) {
    if (!engaged && this.busy.has('estop')) return;
    if (!engaged && releaseGuarded(this.el.estop)) return;  // a double press's 2nd tap
    if (engaged) guardRelease(this.el.estop);
    this.busy.add('estop');
    this.el.estop.classList.add('pending');
    try {
      const res = await api(rigPath(this.rig, '/estop'), { method: 'POST', body: { engaged } });
      if (res && typeof res === 'object' && 'estop' in res) this.#apply(res);
      else this.#apply({ estop: engaged });
    } catch (err) {
      if (err.status !== 401) this.ctx.notify(`${engaged ? 'E-STOP FAILED' : 'E-STOP not released'}: ${err.message}`, 'error');
    } finally {
      this.busy.delete('estop');
      this.el.estop.classList.remove('pending');
    }
  }
}

// ------------------------------------------------------------ helpers

function round3(x) {
  const r = Math.round(x * 1000) / 1000;
  return Object.is(r, -0) ? 0 : r;
}

