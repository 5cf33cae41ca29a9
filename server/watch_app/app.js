// WristPilot watch companion (classic script). Pairs with the server (POST /api/pair), then,
// after Start, streams devicemotion samples over /ws/watch (protocol 1) in batches and
// shows what the server says back: mode, v/omega, staleness, e-stop, gesture acks.
// Written in conservative ES2017 (no ?. or ??) so that older watch runtimes run it.
// A classic script in an IIFE, not an ES module: Tizen 2.3-4.0 web runtimes run no
// modules, and nothing here needs import/export.
(function () {
  'use strict';

  const PROTOCOL = 1;
  const KEY_TOKEN = 'wristpilot.token';
  const KEY_RIG = 'wristpilot.rig';
  const KEY_HAND = 'wristpilot.hand';

  const SEND_INTERVAL_MS = 40;      // batch cadence
  const MAX_BATCH = 50;             // samples per imu frame (protocol limit)
  const MAX_PENDING = 200;          // older samples are dropped beyond this (after a stall)
  const MAX_BUFFERED_BYTES = 65536; // do not pile frames onto a congested socket
  const PING_INTERVAL_MS = 2000;
  const STATE_STALE_MS = 1000;      // no state frame for this long: show STALE
  const NO_MOTION_MS = 2000;        // no devicemotion event this long after Start: warn
  const SILENCE_MS = 8000;          // nothing from the server this long: the link is dead
  const BACKOFF_MIN_MS = 500;
  const BACKOFF_MAX_MS = 8000;
  const BUSY_RETRY_MS = 10000;
  const GESTURE_FLASH_MS = 1000;
  const DEG = Math.PI / 180;

  // Message priorities: a higher one hides a lower one; equal ones: the latest wins.
  const LOW = 1, LINK = 2, FLASH = 3, HIGH = 4;

  const $ = (id) => document.getElementById(id);
  const ui = {
    pairScreen: $('pair-screen'), mainScreen: $('main-screen'),
    pairForm: $('pair-form'), code: $('code'), pair: $('pair'), hand: $('hand'),
    forget: $('forget'), start: $('start'), stop: $('stop'),
    conn: $('conn'), connLabel: $('conn-label'), rtt: $('rtt'),
    mode: $('mode'), estop: $('estop'), stale: $('stale'),
    gesture: $('gesture'), v: $('v'), omega: $('omega'), message: $('message'),
  };

  const base = serverBase();

  const stats = {
    sent_batches: 0, sent_samples: 0, acks: 0,
    motion_events: 0, skipped_events: 0, dropped_samples: 0,
  };

  const app = {
    token: load(KEY_TOKEN), rig: load(KEY_RIG), hand: load(KEY_HAND) === 'left' ? 'left' : 'right',
    screen: null,
    starting: false, streaming: false, startSeq: 0,
    conn: 'offline',          // offline | connecting | connected
    ws: null, opened: false, welcomed: false, seq: 0,
    pending: [],
    mode: null, v: 0, omega: 0, serverStale: false, estop: false,
    lastStateAt: 0, lastFrameAt: 0, rtt: null,
    motionSeen: false, lastGoodAt: -Infinity,
    attempt: 0, retryTimer: null, retryAt: 0,
    wakeLock: null, tizenLock: false,
    sendTimer: null, pingTimer: null, noMotionTimer: null, gestureTimer: null,
  };

  // ---------------------------------------------------------------- utilities

  function serverBase() {
    const configured = typeof window.WRISTPILOT_SERVER === 'string' ? window.WRISTPILOT_SERVER.trim() : '';
    return (configured || location.origin).replace(/\/+$/, '');
  }

  function socketUrl() {
    return base.replace(/^http/i, 'ws') + '/ws/watch';
  }

  function load(key) {
    try { return localStorage.getItem(key); } catch (e) { return null; }
  }

  function save(key, value) {
    try {
      if (value === null || value === undefined) localStorage.removeItem(key);
      else localStorage.setItem(key, value);
    } catch (e) { /* storage unavailable: keep it in memory only */ }
  }

  function now() { return performance.now(); }

  function fixed2(x) {
    if (typeof x !== 'number' || !isFinite(x) || Math.abs(x) < 0.005) return '0.00';
    return x.toFixed(2);
  }

  function modeLabel(mode) {
    if (mode === 'teleoperated') return 'Teleoperated';
    if (mode === 'autonomous' || !mode) return 'Autonomous';
    const s = String(mode);
    return s.charAt(0).toUpperCase() + s.slice(1);
  }

  // FastAPI errors: {"detail": "text"} or {"detail": [{"loc": [...], "msg": "..."}, ...]}.
  function describeDetail(detail) {
    if (typeof detail === 'string') return detail;
    if (Array.isArray(detail)) {
      return detail.map(function (item) {
        if (item && typeof item === 'object') {
          const loc = Array.isArray(item.loc) ? item.loc.filter((p) => p !== 'body').join('.') : '';
          const msg = item.msg || item.message || JSON.stringify(item);
          return loc ? loc + ': ' + msg : msg;
        }
        return String(item);
      }).join('; ');
    }
    if (detail && typeof detail === 'object') return detail.msg || detail.message || JSON.stringify(detail);
    return '';
  }

  function certHint() {
    return base.indexOf('https:') === 0
      ? ' If the server uses its own certificate, open ' + base + ' in this browser once and accept it.'
      : '';
  }

  // ---------------------------------------------------------------- messages

  const messages = new Map(); // key -> {text, prio, order, until}
  let messageOrder = 0;
  let messageTimer = null;

  function setNotice(key, text, prio) {
    if (text) messages.set(key, { text: text, prio: prio || HIGH, order: ++messageOrder, until: 0 });
    else messages.delete(key);
    renderMessage();
  }

  function flashMessage(text, ms) {
    messages.set('flash', { text: text, prio: FLASH, order: ++messageOrder, until: now() + (ms || 4000) });
    renderMessage();
  }

  function renderMessage() {
    const t = now();
    let best = null;
    let nextExpiry = Infinity;
    messages.forEach(function (m, key) {
      if (m.until && m.until <= t) { messages.delete(key); return; }
      if (m.until) nextExpiry = Math.min(nextExpiry, m.until);
      if (!best || m.prio > best.prio || (m.prio === best.prio && m.order > best.order)) best = m;
    });
    ui.message.textContent = best ? best.text : '';
    ui.message.hidden = !best;
    document.body.classList.toggle('has-message', Boolean(best));
    clearTimeout(messageTimer);
    if (nextExpiry < Infinity) messageTimer = setTimeout(renderMessage, nextExpiry - t + 20);
  }

  // ---------------------------------------------------------------- screens and rendering

  function showScreen(name) {
    app.screen = name;
    ui.pairScreen.hidden = name !== 'pair';
    ui.mainScreen.hidden = name !== 'main';
    ui.forget.hidden = name !== 'main';
    document.body.setAttribute('data-screen', name);
    if (name === 'pair') {
      ui.code.value = '';
      setTimeout(function () { try { ui.code.focus(); } catch (e) { /* ignore */ } }, 0);
    }
    render();
  }

  function setConn(state) {
    app.conn = state;
    render();
  }

  function render() {
    ui.start.hidden = app.streaming;
    ui.stop.hidden = !app.streaming;
    ui.start.disabled = app.starting;
    ui.hand.disabled = app.streaming || app.starting;
    document.body.classList.toggle('streaming', app.streaming);
    document.body.classList.toggle('estop', app.estop && app.streaming);
    ui.conn.setAttribute('data-state', app.conn);
    ui.mode.textContent = modeLabel(app.mode);
    ui.mode.setAttribute('data-mode', app.mode || 'autonomous');
    ui.mode.classList.toggle('unknown', app.conn !== 'connected');
    ui.estop.hidden = !app.estop;
    ui.v.textContent = fixed2(app.v);
    ui.omega.textContent = fixed2(app.omega);
    tick();
  }

  // Time-driven parts of the display (called every 250 ms and after each change).
  function tick() {
    const t = now();
    let label = app.conn;
    if (app.conn === 'connected') label = 'connected' + (app.rig ? ' · ' + app.rig : '');
    else if (app.conn === 'offline' && app.streaming && app.retryTimer) {
      label = 'offline · retry in ' + Math.max(1, Math.ceil((app.retryAt - t) / 1000)) + ' s';
    }
    if (ui.connLabel.textContent !== label) ui.connLabel.textContent = label;
    const rtt = app.conn === 'connected' && app.rtt !== null ? Math.round(app.rtt) + ' ms' : '';
    if (ui.rtt.textContent !== rtt) ui.rtt.textContent = rtt;
    const stale = app.streaming && (app.serverStale || !app.welcomed || t - app.lastStateAt > STATE_STALE_MS);
    if (ui.stale.hidden === stale) ui.stale.hidden = !stale;
  }

  function watchdog() {
    if (app.ws && app.streaming && now() - app.lastFrameAt > SILENCE_MS) {
      dropSocket();
      flashMessage('Lost contact with the server; reconnecting.', 3000);
      scheduleRetry(backoffDelay());
    }
    tick();
  }

  // ---------------------------------------------------------------- pairing

  async function pair(ev) {
    ev.preventDefault();
    const code = ui.code.value.replace(/\D/g, '');
    if (code.length !== 6) {
      setNotice('pair', 'Enter the 6-digit code shown on the console.');
      ui.code.focus();
      return;
    }
    setNotice('pair', null);
    ui.pair.disabled = true;
    ui.pair.textContent = 'Pairing…';
    try {
      let res;
      try {
        res = await fetch(base + '/api/pair', {
          method: 'POST',
          headers: { 'Content-Type': 'application/json', 'Accept': 'application/json' },
          body: JSON.stringify({ code: code }),
          cache: 'no-store',
        });
      } catch (e) {
        setNotice('pair', 'Cannot reach the server at ' + base + '.' + certHint());
        return;
      }
      let body = null;
      try { body = await res.json(); } catch (e) { body = null; }
      if (!res.ok) {
        const detail = describeDetail(body && body.detail);
        const what = res.status >= 500 ? 'Server error (' + res.status + ')' : 'Pairing failed (' + res.status + ')';
        setNotice('pair', detail ? (res.status >= 500 ? what + ': ' + detail : detail) : what);
        ui.code.select();
        return;
      }
      if (!body || typeof body.token !== 'string' || !body.token) {
        setNotice('pair', 'The server answered without a token.');
        return;
      }
      app.token = body.token;
      app.rig = typeof body.rig === 'string' ? body.rig : null;
      save(KEY_TOKEN, app.token);
      save(KEY_RIG, app.rig);
      setNotice('pairing', null);
      showScreen('main');
      flashMessage('Paired' + (app.rig ? ' with rig ' + app.rig : '') + '. Tap Start to drive.', 3000);
    } finally {
      ui.pair.disabled = false;
      ui.pair.textContent = 'Pair';
    }
  }

  function forgetPairing() {
    stop();
    app.token = null;
    app.rig = null;
    save(KEY_TOKEN, null);
    save(KEY_RIG, null);
    setNotice('pair', null);
    showScreen('pair');
  }

  // ---------------------------------------------------------------- start / stop

  function sensorProblem() {
    if (window.isSecureContext === false) {
      return 'Not a secure page, so the browser hides the motion sensors. Open it over https:// ' +
        '(accept the certificate once) or on localhost.';
    }
    if (!('DeviceMotionEvent' in window)) return 'This browser gives web pages no motion sensor access (no DeviceMotionEvent).';
    return null;
  }

  async function start() {
    if (app.streaming || app.starting) return;
    if (!('DeviceMotionEvent' in window)) { setNotice('sensor', sensorProblem()); return; }
    app.starting = true;
    const attempt = ++app.startSeq;
    render();
    // Both requests must be made synchronously inside the click (user activation).
    let permission = null;
    if (typeof DeviceMotionEvent.requestPermission === 'function') {
      try { permission = Promise.resolve(DeviceMotionEvent.requestPermission()); } catch (e) { permission = Promise.reject(e); }
    }
    acquireWakeLock();
    try {
      if (permission) {
        let result;
        try { result = await permission; } catch (e) { result = 'denied'; }
        if (attempt !== app.startSeq) return; // stopped (or forgotten) while the prompt was open
        if (result !== 'granted') {
          setNotice('permission', 'Motion access denied. Allow motion & orientation access for this site ' +
            'in the browser settings, then reload.');
          releaseWakeLock();
          return;
        }
        setNotice('permission', null);
      }
      app.streaming = true;
      app.motionSeen = false;
      app.pending.length = 0;
      app.attempt = 0;
      window.addEventListener('devicemotion', onMotion);
      clearTimeout(app.noMotionTimer);
      app.noMotionTimer = setTimeout(function () {
        if (app.streaming && !app.motionSeen) {
          setNotice('motion', 'no motion sensor data within 2 s of Start: this device or browser ' +
            'gives the page no motion events.');
        }
      }, NO_MOTION_MS);
      clearInterval(app.sendTimer);
      app.sendTimer = setInterval(flush, SEND_INTERVAL_MS);
      connect();
    } finally {
      if (attempt === app.startSeq) app.starting = false;
      render();
    }
  }

  function stop() {
    const was = app.streaming || app.starting;
    app.startSeq += 1;
    app.starting = false;
    app.streaming = false;
    window.removeEventListener('devicemotion', onMotion);
    clearTimeout(app.noMotionTimer);
    clearInterval(app.sendTimer);
    app.sendTimer = null;
    clearRetry();
    dropSocket();
    app.pending.length = 0;
    app.serverStale = false;
    if (was) releaseWakeLock();
    ['motion', 'nulls', 'link', 'robot'].forEach(function (k) { messages.delete(k); });
    renderMessage();
    setConn('offline');
  }

  // ---------------------------------------------------------------- keeping the screen on

  async function acquireWakeLock() {
    if (window.tizen && window.tizen.power) {
      try {
        window.tizen.power.request('SCREEN', 'SCREEN_NORMAL');
        app.tizenLock = true;
        setNotice('wake', null);
      } catch (e) {
        setNotice('wake', 'Could not keep the screen on: it may sleep while driving.', LOW);
      }
      return;
    }
    if (!navigator.wakeLock || typeof navigator.wakeLock.request !== 'function') {
      setNotice('wake', 'This browser cannot keep the screen on: it may sleep while driving.', LOW);
      return;
    }
    if (app.wakeLock) return;
    try {
      const lock = await navigator.wakeLock.request('screen');
      if (!app.streaming && !app.starting) { lock.release().catch(function () {}); return; }
      app.wakeLock = lock;
      setNotice('wake', null);
      lock.addEventListener('release', function () { if (app.wakeLock === lock) app.wakeLock = null; });
    } catch (e) {
      setNotice('wake', 'The screen may sleep while driving (wake lock refused: ' + (e && e.name || 'error') + ').', LOW);
    }
  }

  function releaseWakeLock() {
    if (app.tizenLock) {
      app.tizenLock = false;
      try { window.tizen.power.release('SCREEN'); } catch (e) { /* ignore */ }
    }
    const lock = app.wakeLock;
    app.wakeLock = null;
    if (lock) lock.release().catch(function () {});
    setNotice('wake', null);
  }

  function onVisibility() {
    if (document.visibilityState === 'visible' && app.streaming && !app.wakeLock && !app.tizenLock) acquireWakeLock();
  }

  // ---------------------------------------------------------------- sensor samples

  function onMotion(e) {
    stats.motion_events += 1;
    const a = e.accelerationIncludingGravity;
    const r = e.rotationRate;
    if (!a || a.x === null || a.x === undefined || !r || r.alpha === null || r.alpha === undefined) {
      stats.skipped_events += 1;
      // Chromium fires one empty event when it has no sensor; ignore it once real samples flow.
      if (now() - app.lastGoodAt < 1000) return;
      setNotice('nulls', !a || a.x === null || a.x === undefined
        ? 'No accelerometer data (accelerationIncludingGravity is null).'
        : 'No gyroscope data (rotationRate is null).');
      return;
    }
    // W3C: beta is about x, gamma about y, alpha about z; deg/s -> rad/s.
    const raw = [a.x, a.y, a.z, r.beta, r.gamma, r.alpha];
    for (let i = 0; i < 6; i++) {
      if (typeof raw[i] !== 'number' || !isFinite(raw[i])) { stats.skipped_events += 1; return; }
    }
    const s = [Math.round(now() * 100) / 100, raw[0], raw[1], raw[2], raw[3] * DEG, raw[4] * DEG, raw[5] * DEG];
    app.lastGoodAt = now();
    if (!app.motionSeen || messages.has('nulls')) {
      app.motionSeen = true;
      messages.delete('motion');
      messages.delete('nulls');
      renderMessage();
    }
    app.pending.push(s);
    if (app.pending.length > MAX_PENDING) {
      const extra = app.pending.length - MAX_PENDING;
      app.pending.splice(0, extra);
      stats.dropped_samples += extra;
    }
  }

  function flush() {
    const ws = app.ws;
    if (!ws || ws.readyState !== 1 || !app.welcomed || app.pending.length === 0) return;
    if (ws.bufferedAmount > MAX_BUFFERED_BYTES) return;
    while (app.pending.length) {
      const samples = app.pending.splice(0, MAX_BATCH);
      app.seq += 1;
      if (!send({ type: 'imu', seq: app.seq, samples: samples })) return;
      stats.sent_batches += 1;
      stats.sent_samples += samples.length;
    }
  }

  // ---------------------------------------------------------------- socket

  function send(obj) {
    const ws = app.ws;
    if (!ws || ws.readyState !== 1) return false;
    try { ws.send(JSON.stringify(obj)); return true; } catch (e) { return false; }
  }

  function connect() {
    clearRetry();
    dropSocket();
    if (!app.streaming || !app.token) return;
    let ws;
    try {
      ws = new WebSocket(socketUrl());
    } catch (e) {
      setNotice('link', 'Bad server address: ' + base, LINK);
      scheduleRetry(backoffDelay());
      return;
    }
    app.ws = ws;
    app.opened = false;
    app.welcomed = false;
    app.seq = 0;
    app.lastFrameAt = now();
    setConn('connecting');
    ws.onopen = function () {
      if (app.ws !== ws) return;
      app.opened = true;
      app.lastFrameAt = now();
      send({
        type: 'hello', protocol: PROTOCOL, token: app.token, hand: app.hand,
        device: String(navigator.userAgent || 'unknown').slice(0, 200),
      });
    };
    ws.onmessage = function (ev) { if (app.ws === ws) onFrame(ev.data); };
    ws.onclose = function (ev) { if (app.ws === ws) onClosed(ev.code, ev.reason); };
    ws.onerror = function () { /* a close event follows */ };
  }

  function dropSocket() {
    const ws = app.ws;
    app.ws = null;
    app.welcomed = false;
    clearInterval(app.pingTimer);
    app.pingTimer = null;
    if (!ws) return;
    ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
    try { ws.close(1000); } catch (e) { /* ignore */ }
  }

  function onClosed(code, reason) {
    const opened = app.opened;
    app.ws = null;
    app.welcomed = false;
    clearInterval(app.pingTimer);
    app.pingTimer = null;
    if (!app.streaming) { setConn('offline'); return; }
    if (code === 4401) {
      forgetPairing();
      setNotice('pairing', 'pairing expired, pair again with a new code from the console.');
      return;
    }
    if (code === 4400) {
      stop();
      setNotice('link', 'The server speaks a different protocol version' + (reason ? ' (' + reason + ')' : '') +
        '. Update the watch app.', HIGH);
      return;
    }
    if (code === 4410) {
      // The console took control: retrying would only be refused, so wait here.
      stop();
      setNotice('link', 'The experimenter took control of the robot. Press Start when ' +
        'they hand it back.', HIGH);
      return;
    }
    if (code === 4409) {
      setNotice('link', 'Another watch controls this robot. Retrying every 10 s.', HIGH);
      scheduleRetry(BUSY_RETRY_MS);
      return;
    }
    if (!opened) setNotice('link', 'Cannot reach the server at ' + base + '; retrying.' + certHint(), LINK);
    else setNotice('link', 'Connection lost; reconnecting.', LINK);
    scheduleRetry(backoffDelay());
  }

  function backoffDelay() {
    const d = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * Math.pow(2, app.attempt));
    app.attempt = Math.min(app.attempt + 1, 10);
    return Math.min(BACKOFF_MAX_MS, d * (0.75 + Math.random() * 0.5));
  }

  function scheduleRetry(delay) {
    clearRetry();
    app.retryAt = now() + delay;
    app.retryTimer = setTimeout(function () { app.retryTimer = null; connect(); }, delay);
    setConn('offline');
  }

  function clearRetry() {
    clearTimeout(app.retryTimer);
    app.retryTimer = null;
  }

  function onFrame(data) {
    let msg;
    try { msg = JSON.parse(data); } catch (e) { return; }
    if (!msg || typeof msg !== 'object') return;
    app.lastFrameAt = now();
    switch (msg.type) {
      case 'welcome':
        app.welcomed = true;
        app.attempt = 0;
        if (typeof msg.rig === 'string') { app.rig = msg.rig; save(KEY_RIG, app.rig); }
        if (typeof msg.mode === 'string') app.mode = msg.mode;
        app.lastStateAt = now();
        messages.delete('link');
        renderMessage();
        clearInterval(app.pingTimer);
        app.pingTimer = setInterval(ping, PING_INTERVAL_MS);
        ping();
        setConn('connected');
        flush();
        break;
      case 'state':
        applyState(msg);
        break;
      case 'ack':
        stats.acks += 1;
        if (typeof msg.mode === 'string') app.mode = msg.mode;
        vibrate(msg.vibrate);
        flashGesture(msg.gesture);
        render();
        break;
      case 'prompt':
        // Recording: perform this gesture now. Shown like an ack, with its own buzz.
        vibrate(msg.vibrate);
        flashGesture(String(msg.gesture || '') + ' ' + String(msg.repetition || '') + '/' +
                     String(msg.of || ''));
        render();
        break;
      case 'recording':
        flashMessage(msg.state === 'running' ? 'recording: follow the prompts'
                     : 'recording ' + String(msg.state || ''), 3000);
        break;
      case 'error':
        flashMessage(describeDetail(msg.detail) || String(msg.code || 'error'), 4000);
        break;
      case 'pong':
        if (typeof msg.t === 'number' && isFinite(msg.t)) app.rtt = Math.max(0, now() - msg.t);
        tick();
        break;
      default:
        break;
    }
  }

  function applyState(msg) {
    if (typeof msg.mode === 'string') app.mode = msg.mode;
    if (typeof msg.v === 'number') app.v = msg.v;
    if (typeof msg.omega === 'number') app.omega = msg.omega;
    app.serverStale = msg.stale === true;
    app.estop = msg.estop === true;
    app.lastStateAt = now();
    showRobotReason(msg.reason);
    render();
  }

  // Why the robot cannot be driven (link lost, robot fault, not connected yet), as the
  // server says it; shown until a state frame comes without one.
  function showRobotReason(reason) {
    const text = typeof reason === 'string' && reason
      ? reason.charAt(0).toUpperCase() + reason.slice(1) : null;
    const shown = messages.get('robot');
    if ((shown ? shown.text : null) !== text) setNotice('robot', text, HIGH);
  }

  function ping() {
    if (app.welcomed) send({ type: 'ping', t: now() });
  }

  function vibrate(pattern) {
    const p = Array.isArray(pattern) || typeof pattern === 'number' ? pattern : [80];
    try {
      if (typeof navigator.vibrate === 'function') navigator.vibrate(p);
    } catch (e) { /* no vibration motor or no user activation */ }
  }

  function flashGesture(name) {
    if (!name) return;
    ui.gesture.textContent = String(name);
    ui.gesture.classList.remove('flash');
    void ui.gesture.offsetWidth; // restart the CSS animation
    ui.gesture.classList.add('flash');
    clearTimeout(app.gestureTimer);
    app.gestureTimer = setTimeout(function () { ui.gesture.classList.remove('flash'); }, GESTURE_FLASH_MS);
  }

  // ---------------------------------------------------------------- wiring

  function init() {
    ui.hand.value = app.hand;
    ui.hand.addEventListener('change', function () {
      app.hand = ui.hand.value === 'left' ? 'left' : 'right';
      save(KEY_HAND, app.hand);
    });
    ui.code.addEventListener('input', function () {
      const digits = ui.code.value.replace(/\D/g, '').slice(0, 6);
      if (digits !== ui.code.value) ui.code.value = digits;
    });
    ui.pairForm.addEventListener('submit', pair);
    ui.start.addEventListener('click', start);
    ui.stop.addEventListener('click', stop);
    ui.forget.addEventListener('click', forgetPairing);
    document.addEventListener('visibilitychange', onVisibility);
    // Tizen hardware back key: stop driving first, leave the app on a second press.
    document.addEventListener('tizenhwkey', function (e) {
      if (e.keyName !== 'back') return;
      if (app.streaming) { stop(); return; }
      try { window.tizen.application.getCurrentApplication().exit(); } catch (err) { /* not Tizen */ }
    });
    window.addEventListener('pagehide', function () { if (app.streaming) stop(); });

    if (!/^https?:\/\//i.test(base)) {
      setNotice('config', 'No server address: open this page from the WristPilot server, or package it with the server\'s URL.');
    }
    const problem = sensorProblem();
    if (problem) setNotice('sensor', problem);

    setInterval(watchdog, 250);
    showScreen(app.token ? 'main' : 'pair');
  }

  window.wristpilot = {
    get state() {
      return {
        screen: app.screen, streaming: app.streaming, conn: app.conn, welcomed: app.welcomed,
        rig: app.rig, hand: app.hand, mode: app.mode, v: app.v, omega: app.omega,
        stale: !ui.stale.hidden, estop: app.estop, seq: app.seq, pending: app.pending.length, rtt: app.rtt,
        robot: messages.has('robot') ? messages.get('robot').text : null,
      };
    },
    stats: stats,
  };

  init();
})();
