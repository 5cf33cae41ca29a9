// WristPilot console: an on-screen joystick for the remote control (touch, pen and
// mouse through pointer events). Drag the knob; its deflection within the pad gives
// forward (up = +1) and turn (left = +1, counter-clockwise, as the remote frames want),
// each -1..1 and together within the unit circle. Let go (pointer up or cancel, a lost
// capture, or release() on window blur) and the knob springs back to the centre.
//
// The joystick only aims: the robot moves only while the dead man is held as well
// (remote.js), and only if the stick was centred when it was pressed.

import { h } from './dom.js';

export class Joystick {
  /**
   * @param {HTMLElement} container where the pad goes
   * @param {{onChange?: (value: {forward: number, turn: number, active: boolean}) => void,
   *          label?: string}} options
   */
  constructor(container, { onChange = null, label = 'On-screen joystick' } = {}) {
    this.onChange = onChange;
    this.pointerId = null;
    this.value = { forward: 0, turn: 0, active: false };
    this.knob = h('div', { className: 'joystick-knob', 'aria-hidden': 'true' });
    this.pad = h('div', { className: 'joystick', role: 'group',
      'aria-label': `${label}: drag the knob; up drives forward, left turns left; it returns to the centre when let go` },
    h('div', { className: 'joystick-ring', 'aria-hidden': 'true' }), this.knob);
    container.append(this.pad);
    this.listeners = [
      ['pointerdown', (e) => this.#down(e)],
      ['pointermove', (e) => this.#move(e)],
      ['pointerup', (e) => this.#up(e)],
      ['pointercancel', (e) => this.#up(e)],
      ['lostpointercapture', (e) => this.#up(e)],
      ['contextmenu', (e) => e.preventDefault()],
    ];
    for (const [type, fn] of this.listeners) this.pad.addEventListener(type, fn);
    this.#show();
  }

  destroy() {
    for (const [type, fn] of this.listeners) this.pad.removeEventListener(type, fn);
    this.pad.remove();
  }

  /** Back to the centre (e.g. the window lost focus). */
  release() {
    if (this.pointerId !== null) {
      try { this.pad.releasePointerCapture(this.pointerId); } catch { /* already gone */ }
    }
    this.pointerId = null;
    this.#set(0, 0, false);
  }

  #down(e) {
    if (this.pointerId !== null) return; // one finger steers
    if (e.pointerType === 'mouse' && e.button !== 0) return;
    e.preventDefault();
    this.pointerId = e.pointerId;
    try { this.pad.setPointerCapture(e.pointerId); } catch { /* synthetic events */ }
    this.#aim(e);
  }

  #move(e) {
    if (e.pointerId !== this.pointerId) return;
    e.preventDefault();
    this.#aim(e);
  }

  #up(e) {
    if (e.pointerId !== this.pointerId) return;
    this.pointerId = null;
    this.#set(0, 0, false);
  }

  #aim(e) {
    const rect = this.pad.getBoundingClientRect();
    const radius = Math.max(1, Math.min(rect.width, rect.height) / 2 - this.#knobRadius(rect));
    let dx = (e.clientX - (rect.left + rect.width / 2)) / radius;
    let dy = (e.clientY - (rect.top + rect.height / 2)) / radius;
    const r = Math.hypot(dx, dy);
    if (r > 1) { dx /= r; dy /= r; }
    this.#set(-dy, -dx, true);
  }

  #knobRadius(rect) {
    return Math.min(rect.width, rect.height) * 0.17;
  }

  #set(forward, turn, active) {
    const clean = (x) => (Math.abs(x) < 1e-4 ? 0 : Math.max(-1, Math.min(1, x)));
    this.value = { forward: clean(forward), turn: clean(turn), active };
    this.#show();
    this.onChange?.(this.value);
  }

  #show() {
    const { forward, turn, active } = this.value;
    // the knob's offset as a fraction of the travel, set in CSS custom properties
    this.pad.style.setProperty('--jx', String(-turn));
    this.pad.style.setProperty('--jy', String(-forward));
    this.pad.classList.toggle('active', active);
    this.pad.dataset.forward = forward.toFixed(3);
    this.pad.dataset.turn = turn.toFixed(3);
    this.pad.dataset.active = String(active);
  }
}
