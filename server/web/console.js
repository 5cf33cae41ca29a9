// WristPilot experimenter console: the shell. Sign-in with the admin token, the header
// (page nav, rig picker, live indicator, sign-out), the E-STOP banner, notices, and a
// small hash router. Pages are classes with mount(el) / unmount(), listed in PAGES;
// the study-management pages get added there.

import { api, getToken, setToken, clearToken, onUnauthorized, setCsrfToken, rigPath } from './api.js';
import { LivePage } from './live.js';
import { TrainingPage } from './training.js';
import { StudyPage } from './study.js';
import { RemotePage } from './remote.js';
import { DevicesPage } from './devices.js';
import { fill, h, q, qa, showError } from './dom.js';

const RIG_KEY = 'wristpilot.console.rig';
const NOTICE_MS = 8000;
const MAX_NOTICES = 4;

const PAGES = {
  live: { title: 'Live', needsRig: true, create: (ctx) => new LivePage(ctx) },
  training: { title: 'Training', needsRig: true, create: (ctx) => new TrainingPage(ctx) },
  study: { title: 'Study', needsRig: false, create: (ctx) => new StudyPage(ctx) },
  remote: { title: 'Remote', needsRig: true, create: (ctx) => new RemotePage(ctx) },
  devices: { title: 'Devices', needsRig: false, create: (ctx) => new DevicesPage(ctx) },
};
const DEFAULT_PAGE = 'live';
// Pages with a big E-STOP of their own (which also releases it); on the others the
// header's E-STOP and Esc engage it, and the banner follows the rig's state.
const OWN_ESTOP = new Set(['live', 'remote']);
const ESTOP_POLL_MS = 2000;

const el = {
  signinView: q('#signin-view'), signinForm: q('#signin-form'), tokenInput: q('#admin-token'),
  username: q('#username'), password: q('#password'), tokenFields: q('#token-fields'),
  signIn: q('#sign-in'), signinError: q('#signin-error'),
  appView: q('#app-view'), nav: q('#nav'), rig: q('#rig'), rigPick: q('#rig-pick'), rigName: q('#rig-name'),
  live: q('#live'), liveText: q('#live-text'), signOut: q('#sign-out'),
  banner: q('#estop-banner'), page: q('#page'), notices: q('#notices'),
  shellEstop: q('#shell-estop'),
};

// token: the admin token when signed in with it; '' for an account's session (the
// cookie authenticates, api.js adds the CSRF token). signedIn: either way.
const shell = { token: '', signedIn: false, user: '', rigs: [], rig: null, page: null, pageName: null };

// ------------------------------------------------------------ sign-in

function showSignIn(error = '') {
  unmountPage();
  el.appView.hidden = true;
  el.signinView.hidden = false;
  showError(el.signinError, error);
  el.signIn.disabled = false;
  (el.tokenFields.open ? el.tokenInput : el.username).focus();
}

async function signIn(token, { stored = false } = {}) {
  el.signIn.disabled = true;
  el.signinError.hidden = true;
  let data;
  try {
    data = await api('/api/rigs', { token });
  } catch (err) {
    if (err.status === 401) {
      if (stored) clearToken();
      el.tokenInput.value = '';
      showSignIn(stored
        ? 'The stored admin token is no longer valid (wrong token). The server prints a new one at start-up.'
        : 'wrong token: the server refused it. Copy the admin token that “wristpilot serve” printed at start-up.');
    } else {
      if (stored) el.tokenInput.value = token;
      showSignIn(`${err.message} ${err.status ? '' : 'Is the server running? '}Sign in to try again.`.trim());
    }
    return;
  }
  shell.token = token;
  setToken(token);
  el.tokenInput.value = '';
  enter(data, 'admin');
}

/** An experimenter's account: the server sets the session cookie and gives the CSRF token. */
async function signInWithAccount(username, password) {
  el.signIn.disabled = true;
  el.signinError.hidden = true;
  let session;
  try {
    session = await api('/api/auth/login', { method: 'POST', body: { username, password }, token: '' });
  } catch (err) {
    el.password.value = '';
    showSignIn(err.status ? err.message : `${err.message} Is the server running?`);
    return;
  }
  el.password.value = '';
  await resumeSession(session.csrf_token, session.username);
}

/** With a session cookie (a fresh sign-in, or a reload), fetch the rigs and go on. */
async function resumeSession(csrfToken, user) {
  setCsrfToken(csrfToken);
  let data;
  try {
    data = await api('/api/rigs', { token: '' });
  } catch (err) {
    setCsrfToken('');
    showSignIn(err.message);
    return;
  }
  shell.token = '';
  enter(data, user);
}

function enter(data, user) {
  shell.signedIn = true;
  shell.user = user;
  shell.rigs = Array.isArray(data && data.rigs) ? data.rigs.filter((r) => r && r.rig) : [];
  let saved = null;
  try { saved = localStorage.getItem(RIG_KEY); } catch { /* ignore */ }
  shell.rig = (shell.rigs.find((r) => r.rig === saved) || shell.rigs[0] || {}).rig || null;
  renderRigPicker();
  el.signinView.hidden = true;
  el.appView.hidden = false;
  el.signOut.textContent = user === 'admin' ? 'Sign out' : `Sign out ${user}`;
  route();
}

async function signOut(reason = '') {
  // Ends the session on the server too; the cookie goes with it. The sign-in view shows
  // once the server has ended it: a reload before then would find the session alive
  // (keepalive: and a reload cannot cancel the request).
  const ending = shell.signedIn && !shell.token
    ? api('/api/auth/logout', { method: 'POST', token: '', keepalive: true }).catch(() => {})
    : null;
  shell.token = '';
  shell.signedIn = false;
  setCsrfToken('');
  clearToken();
  setLive('offline');
  unmountPage();
  el.appView.hidden = true;
  if (ending) await ending;
  showSignIn(reason);
}

// ------------------------------------------------------------ header

function renderNav() {
  fill(el.nav, Object.entries(PAGES).map(([name, page]) =>
    h('a', { href: `#/${name}`, dataset: { page: name } }, page.title)));
}

function renderRigPicker() {
  fill(el.rig, shell.rigs.map((r) => h('option', { value: r.rig }, r.rig)));
  el.rig.value = shell.rig || '';
  el.rigPick.hidden = shell.rigs.length < 2;
  el.rigName.hidden = shell.rigs.length !== 1;
  el.rigName.textContent = shell.rig ? `rig ${shell.rig}` : '';
}

function setLive(status, detail = '') {
  el.live.dataset.state = status;
  el.liveText.textContent = {
    live: 'live',
    connecting: 'connecting…',
    reconnecting: detail ? `reconnecting · ${detail}` : 'reconnecting…',
    offline: 'offline',
  }[status] || status;
}

function setEstop(engaged) {
  el.banner.hidden = !engaged;
  document.body.classList.toggle('estop-engaged', engaged);
}

function shellEstopShown() {
  return shell.signedIn && !!shell.rig && !OWN_ESTOP.has(shell.pageName);
}

async function engageEstop() {
  if (!shellEstopShown()) return;
  try {
    await api(rigPath(shell.rig, '/estop'), { method: 'POST', body: { engaged: true } });
    setEstop(true);
    notify('E-STOP engaged: the robot is held at zero. Release it on the Live page.', 'error');
  } catch (err) {
    notify(`E-STOP FAILED: ${err.message || err}`, 'error');
  }
}

async function followEstop() {
  if (!shellEstopShown()) return;
  try {
    const state = await api(rigPath(shell.rig));
    if (shellEstopShown()) setEstop(state.estop === true);
  } catch (err) { /* the page reports the server's absence itself */ }
}

function notify(text, kind = 'info') {
  const item = h('div', { className: `notice ${kind}`, role: kind === 'error' ? 'alert' : 'status' },
    h('span', {}, text),
    h('button', { type: 'button', className: 'notice-close', 'aria-label': 'Dismiss', onclick: () => item.remove() }, '×'));
  el.notices.append(item);
  while (el.notices.children.length > MAX_NOTICES) el.notices.firstElementChild.remove();
  setTimeout(() => item.remove(), NOTICE_MS);
}

// ------------------------------------------------------------ pages

function currentPageName() {
  const name = location.hash.replace(/^#\/?/, '').split('/')[0];
  return name in PAGES ? name : DEFAULT_PAGE;
}

function unmountPage() {
  if (shell.page) {
    try { shell.page.unmount(); } catch (err) { console.error(err); }
  }
  shell.page = null;
  shell.pageName = null;
  setEstop(false);
}

function route() {
  if (!shell.signedIn) return;
  const name = currentPageName();
  for (const a of qa('a', el.nav)) a.classList.toggle('active', a.dataset.page === name);
  unmountPage();
  const def = PAGES[name];
  document.title = `${def.title} · WristPilot console`;
  if (def.needsRig && !shell.rig) {
    fill(el.page, h('p', { className: 'empty' }, 'The server runs no rig.'));
    setLive('offline');
    return;
  }
  shell.pageName = name;
  el.shellEstop.hidden = !shellEstopShown();
  followEstop();
  shell.page = def.create({
    rig: shell.rig,
    token: shell.token,
    initialState: shell.rigs.find((r) => r.rig === shell.rig) || null,
    notify, setLive, setEstop, signOut,
  });
  shell.page.mount(el.page);
}

// ------------------------------------------------------------ wiring

function boot() {
  renderNav();
  onUnauthorized(() => signOut('Signed out: the server no longer accepts this sign-in (a wrong or changed admin token, or the account\'s password changed). Sign in again.'));
  el.signinForm.addEventListener('submit', (e) => {
    e.preventDefault();
    if (el.tokenFields.open) {
      const token = el.tokenInput.value.trim();
      if (!token) { showSignIn('Enter the admin token.'); return; }
      signIn(token);
      return;
    }
    const username = el.username.value.trim();
    if (!username || !el.password.value) { showSignIn('Enter your username and password.'); return; }
    signInWithAccount(username, el.password.value);
  });
  el.tokenFields.addEventListener('toggle', () => {
    (el.tokenFields.open ? el.tokenInput : el.username).focus();
  });
  el.signOut.addEventListener('click', () => signOut());
  el.shellEstop.addEventListener('click', () => engageEstop());
  document.addEventListener('keydown', (e) => {
    if (e.key === 'Escape' && !e.repeat) engageEstop();
  });
  setInterval(followEstop, ESTOP_POLL_MS);
  el.rig.addEventListener('change', () => {
    shell.rig = el.rig.value;
    try { localStorage.setItem(RIG_KEY, shell.rig); } catch { /* ignore */ }
    renderRigPicker();
    route();
  });
  window.addEventListener('hashchange', route);
  const token = getToken();
  if (token) {
    el.tokenFields.open = true;
    signIn(token, { stored: true });
    return;
  }
  // A session cookie from an earlier sign-in (a reload): the server says whose.
  api('/api/auth/me', { token: '' })
    .then((me) => (me && me.via === 'session' ? resumeSession(me.csrf_token, me.name) : showSignIn()))
    .catch(() => showSignIn());
}

boot();
