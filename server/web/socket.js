// WristPilot console: the live socket to /ws/console/{rig}. Sends the admin hello,
// hands "state" and "gesture" frames to callbacks (and any other frame, e.g. the remote
// control's {"type": "remote", "claimed": ...}, to onMessage), sends frames of its own
// (send), reconnects with exponential backoff (0.5 s to 8 s, jittered) and reports its
// status: connecting | live | reconnecting.

import { socketUrl } from './api.js';

const BACKOFF_MIN_MS = 500;
const BACKOFF_MAX_MS = 8000;
const CLOSE_UNAUTHORIZED = 4401;

export class LiveSocket {
  /**
   * @param {string} rig
   * @param {string} token admin token
   * @param {{onState?: Function, onGesture?: Function, onStatus?: Function,
   *          onUnauthorized?: Function, onError?: Function, onMessage?: Function,
   *          onClose?: Function}} handlers
   *   onMessage: frames of other types; onClose: the socket closed (a reconnect may follow)
   */
  constructor(rig, token, handlers = {}) {
    this.url = socketUrl(`/ws/console/${encodeURIComponent(rig)}`);
    this.token = token;
    this.handlers = handlers;
    this.ws = null;
    this.attempt = 0;
    this.timer = null;
    this.stopped = true;
    this.refused = false;
    this.liveTimer = null;
    this.status = 'connecting';
  }

  start() {
    this.stopped = false;
    this.#connect();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    this.timer = null;
    this.#drop();
  }

  /** Sends a frame on the open socket (after the hello); false when it is not open. */
  send(frame) {
    const ws = this.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return false;
    try {
      ws.send(JSON.stringify(frame));
      return true;
    } catch {
      return false;
    }
  }

  /** True while the socket is open (frames can be sent). */
  get open() {
    return Boolean(this.ws && this.ws.readyState === WebSocket.OPEN);
  }

  #setStatus(status, detail = '') {
    this.status = status;
    this.handlers.onStatus?.(status, detail);
  }

  #markLive() {
    if (this.status === 'live') return;
    this.attempt = 0;
    this.#setStatus('live');
  }

  #drop() {
    clearTimeout(this.liveTimer);
    const ws = this.ws;
    this.ws = null;
    if (!ws) return;
    ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
    try { ws.close(1000); } catch { /* ignore */ }
  }

  #connect() {
    this.#drop();
    if (this.stopped) return;
    this.#setStatus(this.attempt === 0 ? 'connecting' : 'reconnecting');
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch {
      this.#retry();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      // Signed in with a session, the cookie authenticates the socket: no token to send.
      ws.send(JSON.stringify(this.token ? { type: 'hello', token: this.token } : { type: 'hello' }));
      // Live at the first state frame, or once the hello has stood for a second unrefused.
      clearTimeout(this.liveTimer);
      this.liveTimer = setTimeout(() => { if (this.ws === ws && !this.refused) this.#markLive(); }, 1000);
    };
    ws.onmessage = (ev) => this.#onFrame(ev.data);
    ws.onerror = () => { /* a close event follows */ };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.handlers.onClose?.(ev);
      if (ev.code === CLOSE_UNAUTHORIZED || this.refused) {
        this.stopped = true;
        this.handlers.onUnauthorized?.();
        return;
      }
      this.#retry();
    };
  }

  #retry() {
    if (this.stopped) return;
    const delay = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * 2 ** this.attempt) * (0.75 + Math.random() * 0.5);
    this.attempt = Math.min(this.attempt + 1, 10);
    this.#setStatus('reconnecting', `retry in ${Math.ceil(delay / 1000)} s`);
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.#connect(), Math.min(delay, BACKOFF_MAX_MS));
  }

  #onFrame(data) {
    let msg;
    try { msg = JSON.parse(data); } catch { return; }
    if (!msg || typeof msg !== 'object') return;
    switch (msg.type) {
      case 'state': {
        this.#markLive();
        const { type, ...state } = msg;
        this.handlers.onState?.(state);
        break;
      }
      case 'gesture':
        this.handlers.onGesture?.(msg);
        break;
      case 'error':
        if (msg.code === 'unauthorized') { this.refused = true; return; } // the 4401 close follows
        this.handlers.onError?.(msg);
        break;
      default:
        this.handlers.onMessage?.(msg);
        break;
    }
  }
}
