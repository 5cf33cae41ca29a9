// WristPilot console (and the participant's form page): the DOM helper kit. Building
// elements without innerHTML (every string becomes a text node: h, svg, fill, append),
// escaping for the pages that still write static HTML templates (esc), lookups (q, qa),
// the error line and busy button every form uses, a labelled field, a modal form
// dialog, and offering a blob as a download. Imports nothing: any page may use it.
// Formatting numbers and times is format.js's job.

// ------------------------------------------------------------ building elements

// Props that h() sets as DOM properties (not attributes); false is meaningful for them.
const PROPERTY_KEYS = { hidden: 1, disabled: 1, checked: 1, value: 1, selected: 1, required: 1, multiple: 1 };

/**
 * An HTML element: h('button', {className: 'primary', type: 'button', onclick: fn}, 'Start').
 * Props: className, dataset (an object: each value becomes a data-* attribute),
 * hidden/disabled/checked/value/selected/required/multiple as DOM properties, on<event>
 * functions as listeners, anything else as an attribute (true: present and empty;
 * null, undefined or false: left out). Children as append() takes them.
 */
export function h(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(props || {})) {
    if (value == null || value === false && !(key in PROPERTY_KEYS)) continue;
    if (key === 'className') node.setAttribute('class', value);
    else if (key === 'dataset') Object.assign(node.dataset, value);
    else if (key.startsWith('on') && typeof value === 'function') node.addEventListener(key.slice(2), value);
    else if (key in PROPERTY_KEYS) node[key] = value;
    else node.setAttribute(key, value === true ? '' : String(value));
  }
  append(node, children);
  return node;
}

const SVG_NS = 'http://www.w3.org/2000/svg';

/**
 * An SVG element: svg('line', {x1: 0, y1: 0, class: 'plot-grid'}, ...children). Every
 * attribute is set as given (null, undefined or false: left out; note `class`, not
 * className); children as append() takes them.
 */
export function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value != null && value !== false) node.setAttribute(key, String(value));
  }
  append(node, children);
  return node;
}

/**
 * Appends `children` to `node`: nodes as they are, strings and numbers as text, arrays
 * (nested too) element by element; null, undefined and false are skipped.
 */
export function append(node, children) {
  for (const child of children) {
    if (child == null || child === false) continue;
    if (Array.isArray(child)) append(node, child);
    else node.append(child instanceof Node ? child : String(child));
  }
}

/** Replaces the children of `node` with `children` (same rules as append); returns node. */
export function fill(node, ...children) {
  node.replaceChildren();
  append(node, children);
  return node;
}

const ESCAPES = { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' };

/**
 * `s` (any value; null and undefined as '') as text that is safe inside an HTML
 * template, in element content and in quoted attribute values alike.
 */
export function esc(s) {
  return String(s ?? '').replace(/[&<>"']/g, (c) => ESCAPES[c]);
}

// ------------------------------------------------------------ lookups

/** The first element matching the CSS selector `sel` within `root` (null: none). */
export function q(sel, root = document) {
  return root.querySelector(sel);
}

/** Every element matching `sel` within `root`, as an array. */
export function qa(sel, root = document) {
  return [...root.querySelectorAll(sel)];
}

// ------------------------------------------------------------ forms

/**
 * Shows an error in `node` (an alert paragraph: see errorBox) and unhides it; `err` is
 * an Error (its message is shown) or a string. null, undefined or '' empties and hides it.
 */
export function showError(node, err) {
  if (!node) return;
  const text = err ? (err.message || String(err)) : '';
  node.textContent = text;
  node.hidden = !text;
}

/** An alert paragraph for errors (class sx-error), hidden until showError fills it. */
export function errorBox(id = null) {
  return h('p', { className: 'sx-error', role: 'alert', id, hidden: true });
}

/**
 * Runs `fn` (async) with `button` disabled, and enables the button again afterwards
 * if it is still on the page; resolves to what fn resolves to. button may be null.
 */
export async function busy(button, fn) {
  if (button) button.disabled = true;
  try { return await fn(); } finally { if (button && button.isConnected) button.disabled = false; }
}

/** A labelled form field: <label class="sx-field">Text <control> [hint]</label>. */
export function field(labelText, control, hint = null) {
  return h('label', { className: 'sx-field' },
    h('span', { className: 'sx-label' }, labelText), control,
    hint ? h('span', { className: 'sx-hint' }, hint) : null);
}

/**
 * A modal form: formDialog({id, title, intro, fields: [[label, control, hint]], submitLabel,
 * onSubmit}) shows it; onSubmit() runs on submit and may throw (an Error, an ApiError):
 * its message is shown in the dialog, which stays open; else the dialog closes. The
 * dialog is removed from the page when it closes (Cancel, Escape or done). Ids: `id`,
 * `${id}-title`, `${id}-error`, `${id}-submit`, `${id}-cancel`. Returns the <dialog>.
 */
export function formDialog({ id, title: heading, intro = null, fields, submitLabel, onSubmit }) {
  const error = errorBox(`${id}-error`);
  const submit = h('button', { type: 'submit', className: 'primary', id: `${id}-submit` }, submitLabel);
  const dialog = h('dialog', { className: 'sx-dialog', id, 'aria-labelledby': `${id}-title` });
  const form = h('form', { novalidate: true, onsubmit: async (e) => {
    e.preventDefault();
    showError(error, null);
    await busy(submit, async () => {
      try {
        await onSubmit();
        dialog.close();
      } catch (err) { showError(error, err); }
    });
  } },
  h('h2', { id: `${id}-title` }, heading),
  intro ? h('p', { className: 'sx-hint' }, intro) : null,
  fields.map(([label, control, hint]) => field(label, control, hint)),
  error,
  h('div', { className: 'sx-actions' }, submit,
    h('button', { type: 'button', className: 'quiet', id: `${id}-cancel`, onclick: () => dialog.close() }, 'Cancel')));
  dialog.append(form);
  dialog.addEventListener('close', () => dialog.remove());
  document.body.append(dialog);
  dialog.showModal();
  const first = fields.length ? fields[0][1] : null;
  if (first) first.focus();
  return dialog;
}

// ------------------------------------------------------------ files

/** Offers `blob` as a download called `filename` (a hidden link, clicked once). */
export function saveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = h('a', { href: url, download: filename, hidden: true });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}
