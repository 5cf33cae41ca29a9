// WristPilot console, "Live" page: one rig's state as it happens — the world view (with
// the rig's course: course_view.js), mode and mode switch, v/omega gauges, the course's
// summary and picker, watch and driver status, pairing code, pose, last gesture, and the
// E-STOP; a REC badge while a study trial runs on the rig, whose Start begins the robot's
// trail afresh. Page interface (see console.js): new LivePage(ctx), mount(el),
// unmount().

import { api, rigPath } from './api.js';
import { LiveSocket } from './socket.js';
import { gaugesMarkup, VelocityGauges } from './gauges.js';
import { WorldView } from './world.js';
import { CourseFeed, CourseCard, TrialWatch, viewState } from './course_view.js';
import { guardRelease, releaseGuarded } from './estop_guard.js';
import { q, qa } from './dom.js';
import { age, countdown, degrees, finite, fixed } from './format.js';

const PAIRING_REFRESH_MS = 5000;

const TEMPLATE = `
  <div class="live not-live">
    <section class="world-pane" aria-label="World view">
      <canvas id="world" aria-label="Top-down view of the robot"></canvas>
      <div class="world-tools">
        <button type="button" class="tool" data-act="centre" title="Centre on the robot and follow it">Centre</button>
        <button type="button" class="tool" data-act="fit" title="Show the whole trail">Fit</button>
        <button type="button" class="tool icon" data-act="zoom-in" title="Zoom in" aria-label="Zoom in">+</button>
        <button type="button" class="tool icon" data-act="zoom-out" title="Zoom out" aria-label="Zoom out">&minus;</button>
        <button type="button" class="tool" data-act="clear" title="Forget the trail drawn so far">Clear trail</button>
        <span id="live-rec" class="sr-rec live-rec" role="status" hidden
              title="A study trial runs on this rig: it is recorded"><span class="sr-rec-dot" aria-hidden="true"></span><span data-role="rec-text">REC</span></span>
      </div>
    </section>

    <aside class="side">
      <button id="estop" type="button" class="estop" title="Stop the robot now (Esc)"
              data-sub="stop the robot · Esc">E-STOP</button>

      <div class="side-scroll">
        <section class="card mode-card">
          <div class="card-head">
            <h2>Mode</h2>
            <span class="chip" data-role="armed" hidden>armed</span>
          </div>
          <div id="mode" data-mode="autonomous">Autonomous</div>
          <div class="segmented" role="group" aria-label="Switch mode">
            <button type="button" id="mode-autonomous" data-mode="autonomous" aria-pressed="true">Autonomous</button>
            <button type="button" id="mode-teleoperated" data-mode="teleoperated" aria-pressed="false">Teleoperated</button>
          </div>
        </section>

${gaugesMarkup()}

        <div data-role="course-slot" class="course-slot"></div>

        <section class="card status">
          <dl>
            <dt>Watch</dt>
            <dd><span id="watch" data-state="disconnected"><span class="dot"></span><span data-role="watch-text">not connected</span></span>
                <div class="fine" data-role="watch-device"></div></dd>
            <dt>Pairing code</dt>
            <dd class="keep"><span id="pairing-code" class="code">------</span>
                <span class="fine" data-role="pairing-expiry"></span></dd>
            <dt>Driver</dt>
            <dd><span id="driver" data-state="unknown"><span class="dot"></span><span data-role="driver-text">—</span></span>
                <div class="fine" data-role="driver-detail"></div></dd>
            <dt>Pose</dt>
            <dd id="pose"><span>x <b data-role="x">0.00</b> m</span> <span>y <b data-role="y">0.00</b> m</span> <span>θ <b data-role="theta">0.0</b>°</span></dd>
            <dt>Last gesture</dt>
            <dd><span id="last-gesture"></span> <span class="fine" data-role="gesture-age"></span></dd>
          </dl>
        </section>
      </div>
    </aside>
  </div>`;

export class LivePage {
  /**
   * @param {{rig: string, token: string, initialState?: object, notify: (text: string, kind?: string) => void,
   *          setLive: (status: string, detail?: string) => void, setEstop: (engaged: boolean) => void,
   *          signOut: (reason: string) => void}} ctx
   */
  constructor(ctx) {
    this.ctx = ctx;
    this.rig = ctx.rig;
    this.state = null;
    this.clockOffset = 0;      // local unix seconds minus server unix seconds
    this.lastGesture = null;   // {gesture, at}
    this.pairing = null;       // {code, expiresAt (local ms)}
    this.pairingTimer = null;
    this.tickTimer = null;
    this.busy = new Set();
    this.root = null;
    this.world = null;
    this.socket = null;
    this.courseFeed = null;
    this.courseCard = null;
    this.trials = null;        // TrialWatch: the study trial running on the rig
    this.linkLive = false;     // the console socket is live (REC shows only then)
  }

  mount(el) {
    el.innerHTML = TEMPLATE;
    this.root = el;
    this.gauges = new VelocityGauges(el);
    this.el = {
      world: q('#world', el), estop: q('#estop', el),
      mode: q('#mode', el), armed: q('[data-role="armed"]', el),
      modeButtons: qa('.segmented button', el),
      watch: q('#watch', el), watchText: q('[data-role="watch-text"]', el), watchDevice: q('[data-role="watch-device"]', el),
      pairingCode: q('#pairing-code', el), pairingExpiry: q('[data-role="pairing-expiry"]', el),
      driver: q('#driver', el), driverText: q('[data-role="driver-text"]', el), driverDetail: q('[data-role="driver-detail"]', el),
      pose: q('#pose', el), poseX: q('[data-role="x"]', el), poseY: q('[data-role="y"]', el), poseTheta: q('[data-role="theta"]', el),
      lastGesture: q('#last-gesture', el), gestureAge: q('[data-role="gesture-age"]', el),
      centre: q('[data-act="centre"]', el),
      rec: q('#live-rec', el), recText: q('[data-role="rec-text"]', el),
    };

    this.world = new WorldView(this.el.world, {
      onFollowChange: (follow) => this.el.centre.classList.toggle('attention', !follow),
    });
    q('.world-tools', el).addEventListener('click', (e) => {
      const act = e.target.closest('button')?.dataset.act;
      if (act === 'centre') this.world.centre();
      else if (act === 'fit') this.world.fit();
      else if (act === 'zoom-in') this.world.zoom(1.5);
      else if (act === 'zoom-out') this.world.zoom(1 / 1.5);
      else if (act === 'clear') this.world.clearTrail();
    });
    this.courseCard = new CourseCard({
      rig: this.rig, picker: true, notify: this.ctx.notify,
      onSwitched: () => { this.world.clearTrail(); this.courseFeed.refresh(); },
    });
    q('[data-role="course-slot"]', el).replaceWith(this.courseCard.root);
    this.courseFeed = new CourseFeed(this.rig, {
      onCourse: (detail) => {
        this.world.setCourse(detail ? detail.course : null, detail ? detail.robot : null);
        this.courseCard.setCourse(detail ? detail.course : null);
      },
      onState: (state) => this.world.setCourseState(viewState(state)),
    });
    this.courseFeed.start();
    this.trials = new TrialWatch((trial, started) => {
      // The runner put the robot on the course's start: the old path means nothing there.
      if (started) this.world.clearTrail();
      this.#showRec();
    });
    this.el.estop.addEventListener('click', () => this.#toggleEstop());
    for (const b of this.el.modeButtons) b.addEventListener('click', () => this.#setMode(b.dataset.mode));
    this.onKey = (e) => {
      if (e.key === 'Escape' && !e.repeat && this.state && !this.state.estop) this.#postEstop(true);
    };
    document.addEventListener('keydown', this.onKey);

    if (this.ctx.initialState) this.#apply(this.ctx.initialState);
    this.socket = new LiveSocket(this.rig, this.ctx.token, {
      onState: (s) => this.#apply(s),
      onGesture: (g) => this.#gesture(g),
      onStatus: (status, detail) => {
        this.ctx.setLive(status, detail);
        this.root.firstElementChild.classList.toggle('not-live', status !== 'live');
        this.linkLive = status === 'live';
        this.#showRec();
      },
      onUnauthorized: () => this.ctx.signOut('Signed out: the server no longer accepts this sign-in (a wrong or changed admin token, or the account\'s password changed).'),
      onError: (msg) => this.ctx.notify(msg.detail || msg.code || 'server error', 'error'),
    });
    this.socket.start();
    this.#refreshPairing();
    this.pairingTimer = setInterval(() => this.#refreshPairing(), PAIRING_REFRESH_MS);
    this.tickTimer = setInterval(() => this.#tick(), 1000);
    if (!this.ctx.initialState) {
      api(rigPath(this.rig)).then((s) => this.#apply(s)).catch((err) => this.#reportError(err));
    }
  }

  unmount() {
    this.socket?.stop();
    this.courseFeed?.stop();
    this.world?.destroy();
    clearInterval(this.pairingTimer);
    clearInterval(this.tickTimer);
    document.removeEventListener('keydown', this.onKey);
    this.ctx.setEstop(false);
    if (this.root) this.root.innerHTML = '';
  }

  // ------------------------------------------------------------ state

  #apply(s) {
    if (!s || typeof s !== 'object') return;
    const prev = this.state;
    this.state = { ...(prev || {}), ...s };
    const st = this.state;
    if (Number.isFinite(st.t)) this.clockOffset = Date.now() / 1000 - st.t;

    // mode
    const mode = st.mode === 'teleoperated' ? 'teleoperated' : 'autonomous';
    this.el.mode.textContent = mode === 'teleoperated' ? 'Teleoperated' : 'Autonomous';
    this.el.mode.dataset.mode = mode;
    for (const b of this.el.modeButtons) b.setAttribute('aria-pressed', String(b.dataset.mode === mode));
    this.el.armed.hidden = !st.armed;

    // gauges
    this.gauges.show(st);
    const v = finite(st.v);

    // watch
    const watch = st.watch || {};
    const wstate = !watch.connected ? 'disconnected' : (st.stale ? 'stale' : 'connected');
    this.el.watch.dataset.state = wstate;
    const hand = watch.hand === 'left' ? 'left wrist' : (watch.hand === 'right' ? 'right wrist' : '');
    this.el.watchText.textContent = {
      connected: `connected${hand ? ` · ${hand}` : ''}`,
      stale: 'stale',
      disconnected: 'not connected',
    }[wstate];
    this.el.watchDevice.textContent = wstate === 'stale' ? 'no fresh motion data'
      : (watch.connected && watch.device ? String(watch.device) : '');
    this.el.watchDevice.title = this.el.watchDevice.textContent;
    if (prev && !prev.watch?.connected && watch.connected) this.#refreshPairing(); // code was just used

    // driver
    const driver = st.driver || {};
    const dstatus = String(driver.status ?? 'unknown');
    this.el.driver.dataset.state = dstatus === 'connected' ? 'ok' : 'warn';
    this.el.driverText.textContent = `${driver.kind ?? '?'} · ${dstatus}`;
    this.el.driverDetail.textContent = driverDetail(driver);
    this.el.driverDetail.title = this.el.driverDetail.textContent;
    const fault = st.fault;
    if (fault && fault.reason && prev && (!prev.fault || prev.fault.since !== fault.since)) {
      this.ctx.notify(`Autonomous: ${fault.reason}`, 'error');
    }

    // pose
    const pose = st.pose || {};
    this.el.poseX.textContent = fixed(finite(pose.x), 2);
    this.el.poseY.textContent = fixed(finite(pose.y), 2);
    this.el.poseTheta.textContent = fixed(degrees(finite(pose.theta)), 1);

    // last gesture
    const lg = st.last_gesture;
    if (lg && lg.gesture && (!this.lastGesture || lg.at !== this.lastGesture.at)) {
      this.#showGesture(lg.gesture, lg.at, Boolean(prev));
    }

    // e-stop
    const engaged = st.estop === true;
    this.el.estop.classList.toggle('engaged', engaged);
    this.el.estop.textContent = engaged ? 'Release E-STOP' : 'E-STOP';
    this.el.estop.dataset.sub = engaged ? 'robot held at zero · tap to release' : 'stop the robot · Esc';
    this.el.estop.title = engaged ? 'Let the robot move again' : 'Stop the robot now (Esc)';
    this.el.estop.setAttribute('aria-pressed', String(engaged));
    this.ctx.setEstop(engaged);

    this.world.update({ pose: st.pose, v, mode, estop: engaged });
    if ('course' in s) {
      this.courseFeed.noteSummary(st.course);
      this.courseCard.setSummary(st.course);
    }
    // After the pose: a trial's first frame already has the robot on the course's start.
    this.trials.noteState(s);
  }

  /** REC while a trial runs on the rig and the socket says so as it happens. */
  #showRec() {
    const trial = this.trials ? this.trials.trial : null;
    const on = Boolean(trial) && this.linkLive;
    this.el.rec.hidden = !on;
    this.el.rec.dataset.trialId = trial ? String(trial.id) : '';
    const who = trial && trial.participant ? ` · ${trial.participant}` : '';
    this.el.recText.textContent = trial ? `REC · trial ${trial.number ?? trial.id}${who}` : 'REC';
  }

  #gesture(msg) {
    if (!msg.gesture) return;
    if (typeof msg.mode === 'string' && this.state) this.#apply({ mode: msg.mode });
    this.#showGesture(msg.gesture, msg.at, true);
  }

  #showGesture(name, at, flash) {
    this.lastGesture = { gesture: String(name), at: Number.isFinite(at) ? at : Date.now() / 1000 - this.clockOffset };
    this.el.lastGesture.textContent = this.lastGesture.gesture;
    if (flash) {
      this.el.lastGesture.classList.remove('flash');
      void this.el.lastGesture.offsetWidth;
      this.el.lastGesture.classList.add('flash');
    }
    this.#tick();
  }

  #tick() {
    if (this.lastGesture) {
      const seconds = Date.now() / 1000 - this.clockOffset - this.lastGesture.at;
      this.el.gestureAge.textContent = seconds >= 0 ? `${age(seconds)} ago` : '';
    }
    if (this.pairing && this.pairing.code) {
      const left = (this.pairing.expiresAt - Date.now()) / 1000;
      this.el.pairingExpiry.textContent = left > 0 ? `expires in ${countdown(left)}` : 'expired';
      this.el.pairingCode.classList.toggle('expired', left <= 0);
      if (left <= 0 && !this.busy.has('pairing')) this.#refreshPairing();
    }
  }

  // ------------------------------------------------------------ requests

  async #refreshPairing() {
    if (this.busy.has('pairing')) return;
    this.busy.add('pairing');
    try {
      const p = await api(rigPath(this.rig, '/pairing'));
      const code = p && p.code != null ? String(p.code) : '';
      const expiresIn = Number(p && p.expires_in);
      this.pairing = { code, expiresAt: Date.now() + (Number.isFinite(expiresIn) ? expiresIn * 1000 : 0) };
      this.el.pairingCode.textContent = code || '------';
      this.el.pairingCode.classList.toggle('none', !code);
      if (!code) this.el.pairingExpiry.textContent = 'no code available';
      this.el.pairingCode.title = '';
    } catch (err) {
      if (err.status === 401) return;
      this.el.pairingExpiry.textContent = `could not fetch: ${err.message}`;
    } finally {
      this.busy.delete('pairing');
      this.#tick();
    }
  }

  async #setMode(mode) {
    if (this.busy.has('mode')) return;
    this.busy.add('mode');
    for (const b of this.el.modeButtons) b.disabled = true;
    try {
      const res = await api(rigPath(this.rig, '/mode'), { method: 'POST', body: { mode } });
      if (res && typeof res === 'object' && 'mode' in res) this.#apply(res);
    } catch (err) {
      this.#reportError(err, 'Mode not changed');
    } finally {
      this.busy.delete('mode');
      for (const b of this.el.modeButtons) b.disabled = false;
    }
  }

  #toggleEstop() {
    this.#postEstop(!(this.state && this.state.estop));
  }

  async #postEstop(engaged) {
    // Engaging is never blocked by a request in flight; releasing waits its turn.
    if (!engaged && this.busy.has('estop')) return;
    if (!engaged && releaseGuarded(this.el.estop)) return;  // a double press's 2nd tap
    if (engaged) guardRelease(this.el.estop);
    this.busy.add('estop');
    this.el.estop.classList.add('pending');
    try {
      const res = await api(rigPath(this.rig, '/estop'), { method: 'POST', body: { engaged } });
      if (res && typeof res === 'object') {
        if ('estop' in res) this.#apply(res);
        else if (typeof res.engaged === 'boolean') this.#apply({ estop: res.engaged });
      } else {
        this.#apply({ estop: engaged });
      }
    } catch (err) {
      this.#reportError(err, engaged ? 'E-STOP FAILED' : 'E-STOP not released');
    } finally {
      this.busy.delete('estop');
      this.el.estop.classList.remove('pending');
    }
  }

  #reportError(err, what = '') {
    if (err && err.status === 401) return; // the shell signs out
    const text = err && err.message ? err.message : String(err);
    this.ctx.notify(what ? `${what}: ${text}` : text, 'error');
  }
}

// ------------------------------------------------------------ helpers

/** One line under the driver status: why it is not connected, else what the robot reports. */
function driverDetail(d) {
  if (d.status !== 'connected') return d.detail ? String(d.detail) : '';
  const parts = [];
  const robot = d.robot || {};
  if (robot.subclass) parts.push(`${robot.name || 'robot'} (${robot.subclass})`);
  else if (robot.cmd_vel) parts.push(String(robot.cmd_vel));
  if (d.detail) parts.push(String(d.detail));
  if (typeof d.battery === 'number') parts.push(`battery ${fixed(d.battery, 1)} V`);
  if (d.motors_enabled === false) parts.push('motors off');
  const stall = d.stall || {};
  const stalled = [stall.left && 'left', stall.right && 'right'].filter(Boolean);
  if (stalled.length) parts.push(`stalled ${stalled.join(' + ')}`);
  const bumpers = d.bumpers || {};
  for (const side of ['front', 'rear']) {
    if (Array.isArray(bumpers[side]) && bumpers[side].length) parts.push(`${side} bumper ${bumpers[side].join(',')}`);
  }
  const last = d.last_command;
  if (last && typeof last.v === 'number') {
    parts.push(`last ${last.name ?? 'command'} ${fixed(last.v, 2)} m/s ${fixed(finite(last.omega), 2)} rad/s`);
  }
  return parts.join(' · ');
}
