// WristPilot console, study: one participant's run sheet (#/study/{id}/p/{pid}) and the
// trial runner. The sheet lists the trials in run order with their state and results,
// highlights the next planned one, lets the experimenter move planned trials (a reason
// is required and kept), offers redo for ended trials, and shows the SUS and NASA-TLX
// forms due after each interface block. The runner starts the next trial on the
// console's rig, shows a recording badge and a timer computed from the server's clock
// (a reload mid-trial asks the rig which trial runs and restores the timer), counts
// touched pins (each change is saved at once), takes notes, stops, aborts with a reason
// and shows the saved result at once. Start sets the rig up for the trial (server/study/
// trial_runner.py): a start the rig cannot run is refused with the reason, shown above
// Start until the next attempt; on a real robot the experimenter first confirms the robot
// stands at the course's start. The hint under Start says which clock counts (the
// study's timing rule), and the saved result shows both clocks.
// Corrections: a completed trial's travel time and pins are corrected in a dialog, with a
// reason (the server rescores it and keeps the original, shown in the row); Redo asks
// why too. The History card lists the participant's audit trail, newest first: when,
// who, what changed and why.
// Reachability: the sheet keeps a console socket open to its rig, which closes the moment
// the server goes away; then (once a request confirms the server does not answer) a
// banner says so, the timer stops counting and the REC badge goes off, since nothing here
// can tell whether the trial still records. When the server answers again the sheet
// reloads: the timer from the server's clock, or the trial as the server now has it
// (a restarted server marks it interrupted).

import { api } from './api.js';
import { LiveSocket } from './socket.js';
import { openReplay } from './replay.js';
import { questionnaireState, STATE_LABELS as FORM_STATE_LABELS } from './questionnaire_forms.js';
import { h, fill, showError, busy, errorBox, formDialog } from './dom.js';
import { clock, plural, secs, title } from './format.js';
import { crumbs, paths, INSTRUMENT_TITLES, auditList } from './study_util.js';

const TICK_MS = 100;
const NOTES_SAVE_MS = 1000;   // a pause in typing a trial's notes saves them
const WATCH_MS = 1500;        // while a trial runs: how often to check it (state, pins)
const PROBE_MS = 2000;        // while the server does not answer (and no socket tells): how often to ask
// A check that gets no answer in this long counts as unreachable: a stopped server or a
// network that drops packets closes no socket. Generous, for a loaded server.
const ANSWER_MS = 10000;
const STATE_LABELS = {
  planned: 'planned', running: 'running', completed: 'completed', aborted: 'aborted', interrupted: 'interrupted',
};

/** Milliseconds a trial has been running, from the server's clock when it answered. */
function elapsedAtAnswer(trial, serverTime) {
  const started = Date.parse(trial.started_at);
  const now = Date.parse(serverTime);
  return Number.isFinite(started) && Number.isFinite(now) ? Math.max(0, now - started) : 0;
}

export class RunSheetView {
  constructor(ctx) {
    this.ctx = ctx;
    this.rig = ctx.rig;
    this.studyId = ctx.route.studyId;
    this.participantId = ctx.route.participantId;
    this.alive = false;
    this.sheet = null;
    this.rigTrial = null;       // the trial running on this console's rig (any participant)
    this.running = null;        // {trial, baseMs, baseAt}: this participant's running trial
    this.pins = 0;
    this.pinQueue = Promise.resolve();
    this.pinsPending = 0;       // pin changes sent and not yet answered
    this.notesDraft = null;     // {trialId, value}: notes typed while a trial runs
    this.lastResult = null;     // the trial just stopped or aborted
    this.draft = null;          // trial ids in a new order not yet saved
    this.tickTimer = null;
    this.watchTimer = null;
    this.refusal = '';          // why the last Start was refused (kept across redraws)
    this.realRobot = false;     // the rig drives a real robot: confirm it is at the start
    this.unreachable = false;   // the server stopped answering: timer stopped, REC off
    this.socket = null;
    this.probeTimer = null;
  }

  mount(root) {
    this.alive = true;
    this.crumbBar = crumbs([{ label: 'Studies', href: paths.studies() }, { label: '…' }]);
    this.head = h('div', { className: 'sx-head' });
    this.runner = h('section', { className: 'card sr-runner', id: 'sr-runner', 'aria-label': 'Trial runner' },
      h('p', { className: 'fine' }, 'loading…'));
    this.orderBar = h('div', { className: 'sr-orderbar', hidden: true });
    this.table = h('div', { className: 'sx-table-wrap' });
    this.history = h('div', { className: 'sx-history-wrap', id: 'sr-history-list', 'aria-live': 'polite' },
      h('p', { className: 'fine' }, 'loading…'));
    this.offline = h('div', { className: 'sr-offline', id: 'sr-offline', role: 'alert', hidden: true });
    fill(root, this.crumbBar, this.offline, this.head, this.runner,
      h('section', { className: 'card sx-card' },
        h('div', { className: 'card-head' }, h('h2', {}, 'Run sheet'),
          h('span', { className: 'fine' }, 'move planned trials with ▲ ▼; questionnaires follow each interface block')),
        this.orderBar, this.table),
      h('section', { className: 'card sx-card', id: 'sr-history', 'aria-label': 'History' },
        h('div', { className: 'card-head' }, h('h2', {}, 'History'),
          h('span', { className: 'fine' }, 'every change to this participant and its trials, newest first; kept, never edited')),
        this.history));
    this.load();
    this.watchServer();
  }

  unmount() {
    this.alive = false;
    this.socket?.stop();
    this.socket = null;
    clearTimeout(this.probeTimer);
    clearInterval(this.tickTimer);
    clearTimeout(this.watchTimer);
    if (this.notesTimer) {  // notes typed a moment ago: saved on the way out
      clearTimeout(this.notesTimer);
      this.saveNotes();
    }
  }

  // ---------------------------------------------------------- reachability

  /** The rig's console socket: it closes at once when the server dies or the network
   *  drops, and opens again when the server is back. */
  watchServer() {
    if (!this.rig) return;  // no rig: the requests' failures tell (see watchRunning)
    this.socket = new LiveSocket(this.rig, this.ctx.token, {
      onStatus: (status) => {
        if (!this.alive) return;
        if (status === 'live') this.serverAnswered();
        else if (status === 'reconnecting') this.checkServer();
      },
      onUnauthorized: () => this.ctx.signOut('Signed out: the server no longer accepts this sign-in (a wrong or changed admin token, or the account\'s password changed). Sign in again.'),
    });
    this.socket.start();
  }

  /** The socket dropped: the server is unreachable if a request cannot reach it either
   *  (a socket closed by a server that still answers is only reopened). */
  async checkServer() {
    try {
      await api('/api/health', { signal: AbortSignal.timeout(ANSWER_MS) });
      if (this.alive && !this.socketTells()) this.serverAnswered();
    } catch (err) {
      if (this.alive && err.status === 0) this.serverLost();
    }
  }

  /** Whether the socket will say when the server is back: it is closed and retrying
   *  (an open one did not notice the server stop answering). */
  socketTells() {
    return Boolean(this.socket) && !this.socket.open;
  }

  serverLost() {
    if (!this.alive) return;
    if (!this.unreachable) {
      this.unreachable = true;
      clearInterval(this.tickTimer);  // the shown time stays where it was
      this.tickTimer = null;
      clearTimeout(this.watchTimer);
      this.ctx.setLive('offline');
      fill(this.offline,
        h('b', {}, 'Server unreachable.'),
        this.running
          ? ' The trial timer is stopped and REC is off: this sheet cannot tell whether the trial still records. ' +
            'It picks up when the server answers again.'
          : ' Trials cannot start until the server answers again.');
      this.offline.hidden = false;
      this.showRecording();
      const start = this.runner.querySelector('#sr-start');
      if (start) start.disabled = true;
    }
    if (!this.socketTells()) {
      clearTimeout(this.probeTimer);
      this.probeTimer = setTimeout(() => this.checkServer(), PROBE_MS);
    }
  }

  /** The server answers again: the sheet as the server has it now. */
  async serverAnswered() {
    if (!this.alive || !this.unreachable) return;
    this.unreachable = false;
    clearTimeout(this.probeTimer);
    this.offline.hidden = true;
    this.offline.replaceChildren();
    this.ctx.setLive('live');
    const was = this.running ? this.running.trial : null;
    this.running = null;  // restored from the server's clock, if it still runs
    await this.load();
    if (!this.alive || !was || (this.running && this.running.trial.id === was.id)) return;
    const now = this.sheet && this.sheet.trials.find((t) => t.id === was.id);
    if (now && now.state !== 'running') {
      this.ctx.notify(`Trial ${now.number} is no longer running: it is ${now.state}.`, 'error');
      this.lastResult = now;
      this.renderRunner();
    }
  }

  /** The REC badge: on while a trial runs and the server answers. */
  showRecording() {
    const rec = this.runner.querySelector('#sr-rec');
    const on = Boolean(this.running) && !this.unreachable;
    this.runner.classList.toggle('recording', on);
    if (!rec) return;
    rec.dataset.state = on ? 'on' : 'off';
    rec.classList.toggle('off', !on);
    rec.lastChild.textContent = on ? 'REC' : 'REC off';
    rec.title = on ? 'the trial records' : 'the server does not answer: recording cannot be confirmed';
  }

  // ---------------------------------------------------------- loading

  async load() {
    let sheet, rigState = { trial: null };
    try {
      [sheet, rigState] = await Promise.all([
        api(`/api/study/participants/${this.participantId}/run-sheet`),
        this.rig ? api(`/api/study/rigs/${encodeURIComponent(this.rig)}/running`) : Promise.resolve({ trial: null }),
      ]);
    } catch (err) {
      if (!this.alive) return;
      if (err.status === 0 && this.sheet) {  // the sheet stays as it was, marked unreachable
        this.serverLost();
        return;
      }
      fill(this.runner, h('p', { className: 'sx-error' }, err.status === 404
        ? `Participant ${this.participantId} does not exist.` : `Could not load the run sheet: ${err.message}`));
      this.ctx.fail('', err);
      if (err.status === 0) this.serverLost();
      return;
    }
    if (!this.alive) return;
    this.ctx.reached();
    this.loadHistory(sheet.participant.code);
    if (this.rig) {
      try {
        const rig = await api(`/api/rigs/${encodeURIComponent(this.rig)}`);
        this.realRobot = Boolean(rig.driver && rig.driver.kind !== 'sim');
      } catch { /* the sheet works without it; the server still asks for the confirmation */ }
      if (!this.alive) return;
    }
    this.apply(sheet, rigState.trial);
  }

  /** Takes a fresh run sheet (and, when known, the rig's running trial) and redraws. */
  apply(sheet, rigTrial = undefined) {
    this.sheet = sheet;
    if (rigTrial !== undefined) this.rigTrial = rigTrial;
    const mine = sheet.trials.find((t) => t.state === 'running');
    if (mine) {
      const fromRig = this.rigTrial && this.rigTrial.id === mine.id;
      const source = fromRig ? this.rigTrial : mine;
      const serverTime = fromRig ? this.rigTrial.server_time : sheet.server_time;
      if (!this.running || this.running.trial.id !== mine.id) {
        this.running = { trial: source, baseMs: elapsedAtAnswer(source, serverTime), baseAt: performance.now() };
        this.pins = source.pins || 0;
      } else {
        if (!this.pinsPending) this.pins = mine.pins || 0;
        this.running.trial = { ...this.running.trial, ...mine, pins: this.pins };
      }
      if (this.rigTrial && this.rigTrial.id === mine.id) this.rigTrial = mine;
    } else {
      this.running = null;
      if (this.rigTrial && this.rigTrial.participant_id === sheet.participant.id) this.rigTrial = null;
    }
    if (this.draft && !this.sameTrials(this.draft)) this.draft = null;
    const study = sheet.study;
    const p = sheet.participant;
    this.crumbBar.replaceWith(this.crumbBar = crumbs([
      { label: 'Studies', href: paths.studies() }, { label: study.name, href: paths.study(study.id) },
      { label: `${p.code} run sheet` }]));
    this.renderHead();
    this.renderRunner();
    this.renderTable();
    this.startClock();
  }

  sameTrials(ids) {
    const a = [...ids].sort((x, y) => x - y).join();
    return a === this.sheet.trials.map((t) => t.id).sort((x, y) => x - y).join();
  }

  nextPlanned() {
    return this.sheet.trials.find((t) => t.state === 'planned') || null;
  }

  // ---------------------------------------------------------- header

  renderHead() {
    const { participant: p, study } = this.sheet;
    const consent = p.consent_at
      ? h('span', { className: 'sx-consent yes' }, '✓ consent recorded')
      : h('span', { className: 'sx-consent-cell' }, h('span', { className: 'sx-consent no' }, 'no consent recorded'),
        h('button', { type: 'button', className: 'quiet', id: 'sr-consent', onclick: (e) => this.recordConsent(e.currentTarget) },
          'Record consent'));
    const facts = [p.age_band, p.handedness && `${p.handedness}-handed`, p.prior_experience].filter(Boolean).join(' · ');
    // The wrist the watch is worn on: Start applies it to the rig (and refuses a watch on
    // the other wrist).
    const wrist = h('select', { id: 'sr-hand', 'aria-label': 'Watch wrist',
      onchange: () => this.saveHand(wrist) },
    [['', 'not said'], ['left', 'left wrist'], ['right', 'right wrist']].map(([value, label]) =>
      h('option', { value, selected: (p.hand || '') === value }, label)));
    fill(this.head,
      h('div', { className: 'sx-title' },
        h('h1', {}, `${p.code}`, h('span', { className: 'sx-sub' }, ` · ${study.name}`)),
        h('p', { className: 'sx-meta' }, facts || 'no details recorded', ' · ', consent,
          ' · watch on the ', wrist)),
      h('a', { className: 'quiet sx-button', href: paths.study(study.id) }, 'Participants'),
      h('a', { className: 'quiet sx-button', href: paths.results(study.id) }, 'Results'));
  }

  async saveHand(select) {
    try {
      await api(`/api/study/participants/${this.participantId}/hand`, { method: 'PUT',
        body: { hand: select.value || null } });
      this.ctx.notify(`${this.sheet.participant.code}'s watch wrist saved.`);
      await this.load();
    } catch (err) { this.ctx.fail('Watch wrist not saved', err); }
  }

  async recordConsent(button) {
    await busy(button, async () => {
      try {
        await api(`/api/study/participants/${this.participantId}`, { method: 'PATCH', body: { consent: true } });
        this.ctx.notify(`Consent of ${this.sheet.participant.code} recorded.`);
        await this.load();
      } catch (err) { this.ctx.fail('Consent not recorded', err); }
    });
  }

  // ---------------------------------------------------------- the runner

  renderRunner() {
    const error = this.runnerError = errorBox('sr-runner-error');
    if (this.running) {
      this.renderRunning(error);
      return;
    }
    const next = this.nextPlanned();
    const parts = [];
    if (this.lastResult) parts.push(this.resultPanel(this.lastResult));
    if (!next) {
      parts.push(h('p', { className: 'sr-done' }, 'Every planned trial of this participant has ended.'),
        this.dueText());
    } else {
      const p = this.sheet.participant;
      const otherOnRig = this.rigTrial && this.rigTrial.participant_id !== p.id ? this.rigTrial : null;
      let blocked = '';
      if (!this.rig) blocked = 'The server runs no rig: trials cannot start.';
      else if (!p.consent_at) blocked = `Record ${p.code}'s consent before running trials.`;
      else if (otherOnRig) blocked = `Rig ${this.rig} is running trial ${otherOnRig.number} of ${otherOnRig.participant}: stop it first.`;
      const confirm = this.realRobot && !blocked ? h('input', { type: 'checkbox', id: 'sr-at-start',
        onchange: () => { start.disabled = !confirm.checked || this.unreachable; } }) : null;
      const start = h('button', { type: 'button', id: 'sr-start', className: 'sr-start', disabled: Boolean(blocked) || Boolean(confirm) || this.unreachable,
        onclick: (e) => this.start(next, e.currentTarget, confirm ? confirm.checked : false) }, 'Start');
      parts.push(h('div', { className: 'sr-runner-main' },
        h('div', { className: 'sr-trial-title' },
          h('span', { className: 'sr-kicker' }, 'Next trial'),
          this.trialTitle(next)),
        start),
      blocked ? h('p', { className: 'sr-blocked', role: 'status' }, blocked,
        otherOnRig ? h('a', { href: paths.runSheet(this.studyId, otherOnRig.participant_id) }, ` Open ${otherOnRig.participant}'s run sheet.`) : null)
        : h('p', { className: 'fine', id: 'sr-clock-rule' }, `Runs on rig ${this.rig}, which Start puts on the ${title(next.course)} course. `,
          this.sheet.study.timing === 'manual'
            ? 'The travel time is measured by the server from Start to Stop.'
            : 'The travel time is the course’s: from leaving the start zone to the goal (or the last target), where the trial ends by itself.'));
      if (confirm) {
        parts.push(h('label', { className: 'sr-confirm', id: 'sr-at-start-label' }, confirm,
          ` The robot stands at the start of ${title(next.course)}, facing along the course (rig ${this.rig} drives a real robot: the server cannot put it there).`));
      }
      if (this.refusal) {
        parts.push(h('p', { className: 'sx-error', id: 'sr-refusal', role: 'alert' }, `Not started: ${this.refusal}`));
      }
    }
    parts.push(error);
    fill(this.runner, ...parts);
    this.runner.classList.remove('recording');
    this.runner.dataset.trialId = '';
  }

  trialTitle(t) {
    return h('span', { className: 'sr-trial-name' },
      h('b', {}, title(t.interface)), ' · ', h('b', {}, title(t.course)),
      h('span', { className: 'fine' }, ` · trial ${t.number}${t.attempt > 1 ? `, attempt ${t.attempt}` : ''}`));
  }

  renderRunning(error) {
    const t = this.running.trial;
    const penalty = this.sheet.study.penalty_per_pin_s;
    this.timerEl = h('output', { id: 'sr-timer', className: 'sr-timer', 'aria-label': 'Elapsed time', 'aria-live': 'off' }, '0:00.0');
    this.pinsEl = h('output', { id: 'sr-pins', className: 'sr-pins-count', 'aria-label': 'Touched pins' }, String(this.pins));
    this.penaltyEl = h('span', { className: 'fine', id: 'sr-penalty' });
    const draft = this.notesDraft && this.notesDraft.trialId === t.id ? this.notesDraft.value : null;
    const notes = this.notesEl = h('textarea', { id: 'sr-notes', rows: 2, maxlength: 5000, value: draft ?? (t.notes || ''),
      placeholder: 'anything worth noting about this trial',
      oninput: () => {
        this.notesDraft = { trialId: t.id, value: notes.value };
        // Saved while typing too (a pause of NOTES_SAVE_MS), not only on leaving the field:
        // a reload or a crashed tablet must not lose what was written.
        clearTimeout(this.notesTimer);
        this.notesTimer = setTimeout(() => { this.notesTimer = null; this.saveNotes(); },
          NOTES_SAVE_MS);
      },
      onchange: () => { clearTimeout(this.notesTimer); this.notesTimer = null; this.saveNotes(); } });
    this.pinStateEl = h('span', { className: 'sr-pin-state', id: 'sr-pin-state', role: 'status', dataset: { state: 'saved' } });
    const reason = h('input', { id: 'sr-abort-reason', type: 'text', maxlength: 1000, autocomplete: 'off',
      placeholder: 'why is the trial aborted?' });
    const abortForm = h('form', { className: 'sr-abort-form', hidden: true, novalidate: true,
      onsubmit: (e) => { e.preventDefault(); this.abort(t, reason, e.submitter); } },
    h('label', { className: 'sx-field' }, h('span', { className: 'sx-label' }, 'Reason for aborting (kept with the trial)'), reason),
    h('div', { className: 'sx-actions' },
      h('button', { type: 'submit', className: 'sr-danger', id: 'sr-abort-confirm' }, 'Abort trial'),
      h('button', { type: 'button', className: 'quiet', onclick: () => { abortForm.hidden = true; } }, 'Keep running')));
    fill(this.runner,
      h('div', { className: 'sr-runner-main' },
        h('div', { className: 'sr-trial-title' },
          h('span', { className: 'sr-rec', id: 'sr-rec', role: 'status', dataset: { state: 'on' } },
            h('span', { className: 'sr-rec-dot', 'aria-hidden': 'true' }), h('span', {}, 'REC')),
          this.trialTitle(t),
          t.rig && t.rig !== this.rig ? h('span', { className: 'fine' }, ` · on rig ${t.rig}`) : null),
        this.timerEl,
        h('button', { type: 'button', id: 'sr-stop', className: 'sr-stop', onclick: (e) => this.stop(t, e.currentTarget) }, 'Stop')),
      h('div', { className: 'sr-runner-row' },
        h('div', { className: 'sr-pins', role: 'group', 'aria-label': 'Touched pins' },
          h('span', { className: 'sx-label' }, 'Pins touched'),
          h('button', { type: 'button', id: 'sr-pin-minus', className: 'sr-pin-btn', 'aria-label': 'One pin fewer',
            onclick: () => this.changePins(-1) }, '−'),
          this.pinsEl,
          h('button', { type: 'button', id: 'sr-pin-plus', className: 'sr-pin-btn', 'aria-label': 'One more touched pin',
            onclick: () => this.changePins(+1) }, '+'),
          this.penaltyEl, this.pinStateEl),
        h('label', { className: 'sx-field sr-notes' }, h('span', { className: 'sx-label' }, 'Notes'), notes),
        h('button', { type: 'button', className: 'quiet sr-abort', id: 'sr-abort', onclick: () => {
          abortForm.hidden = false; reason.focus();
        } }, 'Abort…')),
      abortForm, error);
    this.penaltyPerPin = penalty;
    this.showPins();
    this.runner.dataset.trialId = String(t.id);
    this.showRecording();
  }

  resultPanel(t) {
    const redo = h('button', { type: 'button', className: 'quiet', id: 'sr-redo-last', onclick: () => this.redo(t) },
      'Redo this trial…');
    if (t.state !== 'completed') {
      return h('div', { className: 'sr-result aborted', id: 'sr-result', role: 'status' },
        h('p', {}, h('b', {}, `Trial ${t.number} ${t.state}`), ` (${title(t.interface)} · ${title(t.course)}): ${t.abort_reason || 'no reason given'}. It is kept, marked ${t.state}.`),
        redo);
    }
    return h('div', { className: 'sr-result', id: 'sr-result', role: 'status' },
      h('p', { className: 'sr-result-title' }, h('b', {}, `Saved: trial ${t.number}`),
        ` · ${title(t.interface)} · ${title(t.course)}`),
      h('dl', { className: 'sr-result-values' },
        h('div', {}, h('dt', {}, t.timing ? `Travel (${t.timing === 'course' ? 'course clock' : 'Start → Stop'})` : 'Travel'),
          h('dd', { dataset: { role: 'travel' } }, secs(t.travel_time_s, 2))),
        t.timing ? h('div', { className: 'fine' }, h('dt', {}, 'Clocks'), h('dd', { dataset: { role: 'clocks' } },
          `course ${secs(t.course_time_s, 2)} · Start → Stop ${secs(t.manual_time_s, 2)}`)) : null,
        h('div', {}, h('dt', {}, 'Pins'), h('dd', { dataset: { role: 'pins' } }, String(t.pins))),
        h('div', {}, h('dt', {}, 'Penalty'), h('dd', { dataset: { role: 'penalty' } }, secs(t.penalty_s, 1))),
        h('div', { className: 'total' }, h('dt', {}, 'Total'), h('dd', { dataset: { role: 'total' } }, secs(t.total_time_s, 2)))),
      t.corrected && t.original ? h('p', { className: 'fine', dataset: { role: 'original' } },
        `Corrected (${t.correction_reason}); originally ${secs(t.original.travel_time_s, 2)}, ${plural(t.original.pins, 'pin')}.`) : null,
      h('div', { className: 'sx-actions' }, redo,
        h('button', { type: 'button', className: 'quiet', id: 'sr-correct-last', onclick: () => this.correct(t) }, 'Correct…')));
  }

  /** What is due now: the questionnaires of finished blocks neither answered nor
   * skipped (the next block's Start waits for them). */
  dueText() {
    const due = this.sheet.questionnaires.filter((q) => questionnaireState(q) === 'due');
    if (!due.length) return null;
    return h('p', { className: 'sr-due-text' }, 'Due now: ',
      due.map((q, i) => [i ? ', ' : '', h('a', { href: paths.form(this.studyId, this.participantId, q.instrument, q.interface) },
        `${INSTRUMENT_TITLES[q.instrument]} for ${title(q.interface)}`)]));
  }

  startClock() {
    clearInterval(this.tickTimer);
    clearTimeout(this.watchTimer);
    if (!this.running || this.unreachable) return;
    const tick = () => {
      if (!this.running || !this.timerEl) return;
      const ms = this.running.baseMs + (performance.now() - this.running.baseAt);
      this.timerEl.textContent = clock(ms);
      this.timerEl.dataset.elapsedMs = String(Math.round(ms));
    };
    tick();
    this.tickTimer = setInterval(tick, TICK_MS);
    this.watchTimer = setTimeout(() => this.watchRunning(), WATCH_MS);
  }

  /** While a trial runs, checks now and then that it still does (another console may
   *  have stopped it, or the server restarted and marked it interrupted). */
  async watchRunning() {
    if (!this.alive || !this.running) return;
    const id = this.running.trial.id;
    try {
      const trial = await api(`/api/study/trials/${id}`, { signal: AbortSignal.timeout(ANSWER_MS) });
      if (!this.alive || !this.running || this.running.trial.id !== id) return;
      this.ctx.reached();
      if (trial.state === 'running' && !this.pinsPending && trial.pins !== this.pins) {
        this.pins = trial.pins;  // touched pins the course counted by itself
        this.showPins();
      }
      if (trial.state === 'completed') {
        this.ctx.notify(`Trial ${trial.number} completed (at the course's finish, or from ` +
          `another console): total ${secs(trial.total_time_s, 2)}.`);
        this.running = null;
        this.lastResult = trial;
        await this.load();
        return;
      }
      if (trial.state !== 'running') {
        this.ctx.notify(`Trial ${trial.number} is no longer running: it is ${trial.state}.`, 'error');
        this.running = null;
        this.lastResult = trial;
        await this.load();
        return;
      }
    } catch (err) {
      if (err.status === 0) this.serverLost();
    }
    if (this.alive && this.running && !this.unreachable) {
      this.watchTimer = setTimeout(() => this.watchRunning(), WATCH_MS);
    }
  }

  showPins() {
    if (!this.pinsEl) return;
    this.pinsEl.textContent = String(this.pins);
    this.penaltyEl.textContent = this.pins ? `+${secs(this.pins * this.penaltyPerPin, 1)} penalty` : 'no penalty';
    const minus = this.runner.querySelector('#sr-pin-minus');
    if (minus) minus.disabled = this.pins <= 0;
    this.showPinState(this.pinsPending ? 'saving' : 'saved');
  }

  showPinState(state) {
    if (!this.pinStateEl) return;
    this.pinStateEl.dataset.state = state;
    this.pinStateEl.textContent = { saving: 'saving…', saved: 'saved', error: 'not saved: sent again with Stop' }[state];
  }

  async start(trial, button, atStartConfirmed = false) {
    showError(this.runnerError, null);
    this.refusal = '';
    document.getElementById('sr-refusal')?.remove();
    await busy(button, async () => {
      let started;
      try {
        started = await api(`/api/study/trials/${trial.id}/start`, { method: 'POST',
          body: { rig: this.rig, at_start_confirmed: atStartConfirmed } });
      } catch (err) {
        showError(this.runnerError, err);
        if (err.status === 0) this.ctx.fail('', err);
        if (err.status === 409) {
          // Shown above Start, through the redraw: the rig was not ready for the trial.
          this.refusal = err.message || String(err);
          this.load();
        }
        return;
      }
      this.refusal = '';
      this.lastResult = null;
      this.rigTrial = started;
      this.running = { trial: started, baseMs: elapsedAtAnswer(started, started.server_time), baseAt: performance.now() };
      this.pins = started.pins || 0;
      this.pinsPending = 0;
      this.notesDraft = null;
      this.pinQueue = Promise.resolve();
      this.renderRunner();
      this.startClock();
      this.refreshSheet();
    });
  }

  async refreshSheet() {
    try {
      const sheet = await api(`/api/study/participants/${this.participantId}/run-sheet`);
      if (this.alive) this.apply(sheet);
    } catch (err) { this.ctx.fail('Run sheet not refreshed', err); }
    this.loadHistory();
  }

  /** The participant's audit trail into the History card, newest first. */
  async loadHistory(code = this.sheet && this.sheet.participant.code) {
    let entries;
    try {
      entries = (await api(`/api/study/studies/${this.studyId}/audit?participant_id=${this.participantId}`)).entries;
    } catch (err) {
      if (this.alive) fill(this.history, h('p', { className: 'sx-error' }, `Could not load the history: ${err.message}`));
      return;
    }
    if (!this.alive) return;
    fill(this.history, auditList([...entries].reverse(), code ? `participant ${code} ` : ''));
  }

  /** +1 / -1 pin: shown at once, saved at once (in order, one request after another).
   *  Sent as a change to the stored count, not a count: a course that scores by itself
   *  adds the pins it sees there too, and neither may overwrite the other. */
  changePins(delta) {
    if (!this.running) return;
    const value = Math.max(0, this.pins + delta);
    if (value === this.pins) return;
    this.pins = value;
    this.showPins();
    const id = this.running.trial.id;
    this.pinsPending += 1;
    this.showPinState('saving');
    this.pinQueue = this.pinQueue.then(async () => {
      let failed = false;
      let stored = null;
      try {
        stored = await api(`/api/study/trials/${id}`, { method: 'PATCH', body: { add_pins: delta } });
      } catch (err) {
        failed = true;
        this.ctx.fail(`Pin change (${delta > 0 ? '+' : ''}${delta}) not saved`, err);
      }
      this.pinsPending -= 1;
      if (stored && !this.pinsPending && this.running && this.running.trial.id === id) {
        this.pins = stored.pins;  // the server's count, the course's touches included
        this.showPins();
      }
      if (failed) this.showPinState('error');
      else if (!this.pinsPending) this.showPinState('saved');
    });
  }

  async saveNotes() {
    if (!this.running || !this.notesEl) return;
    const id = this.running.trial.id;
    const notes = this.notesEl.value;
    try {
      await api(`/api/study/trials/${id}`, { method: 'PATCH', body: { notes } });
    } catch (err) { this.ctx.fail('Notes not saved', err); }
  }

  async stop(trial, button) {
    showError(this.runnerError, null);
    await busy(button, async () => {
      await this.pinQueue;
      let stopped;
      try {
        // No pins: every change is stored as it is made, and the course's own count with
        // them; sending this page's count would overwrite what it has not seen yet.
        stopped = await api(`/api/study/trials/${trial.id}/stop`, { method: 'POST',
          body: { notes: this.notesEl ? this.notesEl.value : undefined } });
      } catch (err) {
        showError(this.runnerError, err);
        if (err.status === 0) this.ctx.fail('', err);
        if (err.status === 409) this.load();
        return;
      }
      this.ended(stopped);
      this.ctx.notify(`Trial ${stopped.number} saved: total ${secs(stopped.total_time_s, 2)}.`);
    });
  }

  async abort(trial, reasonInput, button) {
    const reason = reasonInput.value.trim();
    if (!reason) {
      showError(this.runnerError, new Error('Reason: say why the trial is aborted; the reason is kept with it.'));
      reasonInput.focus();
      return;
    }
    showError(this.runnerError, null);
    await busy(button, async () => {
      await this.pinQueue;
      try {
        const aborted = await api(`/api/study/trials/${trial.id}/abort`, { method: 'POST', body: { reason } });
        this.ended(aborted);
        this.ctx.notify(`Trial ${aborted.number} aborted; it is kept, marked aborted.`);
      } catch (err) {
        showError(this.runnerError, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }

  ended(trial) {
    clearInterval(this.tickTimer);
    clearTimeout(this.watchTimer);
    this.running = null;
    this.rigTrial = null;
    this.timerEl = null;
    this.pinsEl = null;
    this.pinStateEl = null;
    this.notesDraft = null;
    this.lastResult = trial;
    const i = this.sheet.trials.findIndex((t) => t.id === trial.id);
    if (i >= 0) this.sheet.trials[i] = { ...this.sheet.trials[i], ...trial };
    this.renderRunner();
    this.renderTable();
    this.refreshSheet();
  }

  /** Redo asks why (kept with the new attempt and in the history); an aborted or
   *  interrupted trial's reason is offered. */
  redo(trial) {
    const reason = h('input', { id: 'sr-redo-reason', type: 'text', maxlength: 1000, autocomplete: 'off',
      value: trial.state === 'completed' ? '' : (trial.abort_reason || ''),
      placeholder: 'e.g. the robot slipped on the second gate' });
    formDialog({
      id: 'sr-redo-dialog', title: `Redo trial ${trial.number}`,
      intro: `${title(trial.interface)} · ${title(trial.course)}: a new attempt is planned right after it; this one is kept` +
        (trial.state === 'completed' ? ', and the new attempt counts once it completes.' : '.'),
      fields: [['Reason (kept with the new attempt)', reason]],
      submitLabel: 'Plan the redo',
      onSubmit: async () => {
        const why = reason.value.trim();
        if (!why) { reason.focus(); throw new Error('Reason: say why the trial is run again; it is kept with the new attempt.'); }
        const redo = await api(`/api/study/trials/${trial.id}/redo`, { method: 'POST', body: { reason: why } });
        this.ctx.notify(`Attempt ${redo.attempt} of ${title(redo.interface)} · ${title(redo.course)} planned right after trial ${trial.number}.`);
        if (this.lastResult && this.lastResult.id === trial.id) this.lastResult = null;
        await this.refreshSheet();
      },
    });
  }

  /** The Correct dialog of a completed trial: travel time and pins, with a reason. The
   *  server rescores the trial and keeps the original result. */
  correct(trial) {
    const travel = h('input', { id: 'sr-correct-travel', type: 'number', min: 0, step: 0.01, inputmode: 'decimal',
      value: trial.travel_time_s == null ? '' : String(trial.travel_time_s) });
    const pins = h('input', { id: 'sr-correct-pins', type: 'number', min: 0, max: 1000, step: 1, inputmode: 'numeric',
      value: String(trial.pins) });
    const reason = h('input', { id: 'sr-correct-reason', type: 'text', maxlength: 1000, autocomplete: 'off',
      placeholder: 'e.g. the video shows a second touched pin' });
    const was = trial.original ? `originally ${secs(trial.original.travel_time_s, 2)}, ${plural(trial.original.pins, 'pin')}; ` : '';
    formDialog({
      id: 'sr-correct-dialog', title: `Correct trial ${trial.number}`,
      intro: `${title(trial.interface)} · ${title(trial.course)}: ${was}now ${secs(trial.travel_time_s, 2)}, ${plural(trial.pins, 'pin')}, ` +
        `total ${secs(trial.total_time_s, 2)}. The trial is rescored; the values before are kept in its history.`,
      fields: [['Travel time (s)', travel], ['Pins touched', pins], ['Reason (required, kept with the correction)', reason]],
      submitLabel: 'Save correction',
      onSubmit: async () => {
        const body = {};
        const seconds = travel.value.trim() === '' ? null : Number(travel.value);
        if (seconds !== null && (!Number.isFinite(seconds) || seconds < 0 || seconds >= 86400)) {
          travel.focus(); throw new Error('Travel time: a number of seconds from 0 to 86400.');
        }
        const count = Number(pins.value);
        if (!Number.isInteger(count) || count < 0 || count > 1000) {
          pins.focus(); throw new Error('Pins: a whole number from 0 to 1000.');
        }
        if (seconds !== null && seconds !== trial.travel_time_s) body.travel_time_s = seconds;
        if (count !== trial.pins) body.pins = count;
        if (!Object.keys(body).length) throw new Error('Nothing to correct: change the travel time or the pins.');
        const why = reason.value.trim();
        if (!why) { reason.focus(); throw new Error('Reason: say why the result is corrected; it is kept with the correction.'); }
        const corrected = await api(`/api/study/trials/${trial.id}`, { method: 'PATCH', body: { ...body, reason: why } });
        this.ctx.notify(`Trial ${corrected.number} corrected: total ${secs(corrected.total_time_s, 2)}.`);
        if (this.lastResult && this.lastResult.id === corrected.id) this.lastResult = corrected;
        await this.refreshSheet();
      },
    });
  }

  // ---------------------------------------------------------- the table

  order() {
    const byId = new Map(this.sheet.trials.map((t) => [t.id, t]));
    return (this.draft || this.sheet.trials.map((t) => t.id)).map((id) => byId.get(id));
  }

  renderTable() {
    const trials = this.order();
    const next = this.nextPlanned();
    const lastOfInterface = new Map();
    trials.forEach((t, i) => lastOfInterface.set(t.interface, i));
    const rows = [];
    trials.forEach((t, i) => {
      rows.push(this.trialRow(t, i, trials, next));
      if (lastOfInterface.get(t.interface) === i) rows.push(this.questionnaireRow(t.interface));
    });
    fill(this.table, h('table', { className: 'sx-table sr-table', id: 'sr-trials' },
      h('thead', {}, h('tr', {}, ['', 'Interface', 'Course', 'Try', 'State', 'Travel', 'Pins', 'Total', ''].map((x) => h('th', { scope: 'col' }, x)))),
      h('tbody', {}, rows)));
    this.renderOrderBar();
  }

  trialRow(t, i, trials, next) {
    const movable = t.state === 'planned';
    const up = movable && i > 0 && trials[i - 1].state === 'planned';
    const down = movable && i < trials.length - 1 && trials[i + 1].state === 'planned';
    const isNext = !this.draft && next && next.id === t.id;
    const notes = [
      t.abort_reason ? `reason: ${t.abort_reason}` : '',
      t.reorder_reason ? `moved: ${t.reorder_reason}` : '',
      t.redo_reason ? `redo: ${t.redo_reason}` : '',
      t.corrected && t.original ? `corrected (was ${secs(t.original.travel_time_s, 2)}, ${plural(t.original.pins, 'pin')}): ${t.correction_reason}` : '',
      t.notes ? `notes: ${t.notes}` : '',
      t.state === 'completed' && !t.counted ? 'not counted (a later attempt counts)' : '',
      t.source === 'import' ? 'imported' : '',
    ].filter(Boolean);
    const actions = [];
    if (movable) {
      actions.push(h('button', { type: 'button', className: 'sr-move', disabled: !up, 'aria-label': `Move trial ${t.number} up`,
        onclick: () => this.move(i, -1) }, '▲'));
      actions.push(h('button', { type: 'button', className: 'sr-move', disabled: !down, 'aria-label': `Move trial ${t.number} down`,
        onclick: () => this.move(i, +1) }, '▼'));
    } else if (t.state !== 'running') {
      actions.push(h('button', { type: 'button', className: 'quiet sr-redo', 'aria-label': `Redo trial ${t.number}`,
        onclick: () => this.redo(t) }, 'Redo…'));
    }
    if (t.state === 'completed') {
      actions.push(h('button', { type: 'button', className: 'quiet sr-correct', 'aria-label': `Correct trial ${t.number}`,
        onclick: () => this.correct(t) }, 'Correct…'));
    }
    if (['completed', 'aborted', 'interrupted'].includes(t.state) && t.source !== 'import') {
      actions.push(h('button', { type: 'button', className: 'quiet sr-replay', 'aria-label': `Replay trial ${t.number}`,
        onclick: () => openReplay(t, { notify: this.ctx.notify }) }, 'Replay'));
    }
    return h('tr', { className: ['sr-row', `state-${t.state}`, isNext ? 'sr-next' : ''].join(' '),
      dataset: { trialId: String(t.id), state: t.state } },
    h('td', { className: 'num sr-number' }, String(t.number)),  // the number the notices, history and exports use
    h('td', {}, title(t.interface)),
    h('td', {}, title(t.course)),
    h('td', { className: 'num' }, String(t.attempt)),
    h('td', {},
      h('span', { className: `sr-state state-${t.state}` }, STATE_LABELS[t.state] || t.state),
      isNext ? h('span', { className: 'sr-next-tag' }, 'next') : null,
      t.counted ? h('span', { className: 'sr-counted', title: 'the attempt the analysis uses' }, 'counted') : null,
      notes.length ? h('div', { className: 'sr-row-notes' }, notes.join(' · ')) : null),
    h('td', { className: 'num' }, secs(t.travel_time_s, 2)),
    h('td', { className: 'num' }, t.state === 'planned' ? '—' : String(t.pins)),
    h('td', { className: 'num sr-total' }, secs(t.total_time_s, 2)),
    h('td', { className: 'sx-cell-actions' }, actions));
  }

  questionnaireRow(iface) {
    const forms = this.sheet.questionnaires.filter((q) => q.interface === iface);
    const buttons = forms.map((q) => {
      const state = questionnaireState(q);
      const done = state === 'answered' || state === 'skipped';
      return h('a', { className: `sr-q ${state}`,
        href: paths.form(this.studyId, this.participantId, q.instrument, q.interface),
        title: q.skip_reason || undefined,
        dataset: { instrument: q.instrument, interface: q.interface, state } },
      h('b', {}, `${done ? '✓ ' : ''}${INSTRUMENT_TITLES[q.instrument]}`), h('span', {}, FORM_STATE_LABELS[state]));
    });
    return h('tr', { className: 'sr-qrow', dataset: { interface: iface } },
      h('td', { colspan: 9 }, h('div', { className: 'sr-qcell' },
        h('span', { className: 'sr-qlabel' }, `After the ${title(iface)} block:`), buttons)));
  }

  move(i, delta) {
    const ids = this.order().map((t) => t.id);
    const j = i + delta;
    if (j < 0 || j >= ids.length) return;
    [ids[i], ids[j]] = [ids[j], ids[i]];
    const original = this.sheet.trials.map((t) => t.id);
    this.draft = ids.join() === original.join() ? null : ids;
    this.renderTable();
    const focusRow = this.table.querySelectorAll('tr.sr-row')[j];
    const button = focusRow && focusRow.querySelectorAll('.sr-move')[delta < 0 ? 0 : 1];
    if (button && !button.disabled) button.focus();
  }

  renderOrderBar() {
    if (!this.draft) { this.orderBar.hidden = true; this.orderBar.replaceChildren(); return; }
    const reason = h('input', { id: 'sr-order-reason', type: 'text', maxlength: 1000, autocomplete: 'off',
      placeholder: 'e.g. the slalom course is being rebuilt' });
    const error = errorBox();
    const save = h('button', { type: 'submit', className: 'primary', id: 'sr-order-save' }, 'Save new order');
    fill(this.orderBar, h('form', { novalidate: true, onsubmit: (e) => { e.preventDefault(); this.saveOrder(reason, error, save); } },
      h('p', {}, h('b', {}, 'The order has changed.'), ' Say why (kept with every moved trial), then save.'),
      h('div', { className: 'sx-row' },
        h('label', { className: 'sx-field sr-reason' }, h('span', { className: 'sx-label' }, 'Reason for the new order'), reason),
        save,
        h('button', { type: 'button', className: 'quiet', onclick: () => { this.draft = null; this.renderTable(); } }, 'Undo changes')),
      error));
    this.orderBar.hidden = false;
  }

  async saveOrder(reasonInput, error, button) {
    const reason = reasonInput.value.trim();
    if (!reason) {
      showError(error, new Error('Reason: say why the order changes; it is kept with the moved trials.'));
      reasonInput.focus();
      return;
    }
    showError(error, null);
    await busy(button, async () => {
      try {
        const sheet = await api(`/api/study/participants/${this.participantId}/order`, { method: 'POST',
          body: { trial_ids: this.draft, reason } });
        this.draft = null;
        this.ctx.notify('New run order saved.');
        if (this.alive) this.apply(sheet);
      } catch (err) {
        showError(error, err);
        if (err.status === 0) this.ctx.fail('', err);
      }
    });
  }
}
