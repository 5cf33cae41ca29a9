// WristPilot console (and the participant's form page): the formatting kit. Numbers,
// seconds, percentages, angles, clocks, dates and counted nouns as the pages show them.
// A value that is missing (null, undefined, NaN, ±Infinity, not a number) shows as DASH
// wherever a function says so. Imports nothing.

/** What a missing value shows as. */
export const DASH = '—';

/** Degrees per radian. */
export const RAD2DEG = 180 / Math.PI;

const isNumber = (x) => typeof x === 'number' && Number.isFinite(x);
const pad2 = (n) => String(n).padStart(2, '0');

// ------------------------------------------------------------ numbers

/** `x` when it is a finite number, else `fallback` (0): for readings that may be absent. */
export function finite(x, fallback = 0) {
  return isNumber(x) ? x : fallback;
}

/** `x` with `digits` decimals (toFixed: "-0.0" stays), or DASH. num(2.345, 2) -> "2.35" */
export function num(x, digits = 1) { return isNumber(x) ? x.toFixed(digits) : DASH; }

/**
 * A live reading: `x` (a finite number) with `digits` decimals and never "-0.00" (a
 * value that rounds to zero shows as "0.00"), so a gauge at rest does not flicker a sign.
 */
export function fixed(x, digits) {
  const s = x.toFixed(digits);
  return Number(s) === 0 ? (0).toFixed(digits) : s;
}

/** Seconds with a unit: secs(28.314, 2) -> "28.31 s"; DASH when missing. */
export function secs(x, digits = 1) { return isNumber(x) ? `${x.toFixed(digits)} s` : DASH; }

/** A span between two times given in milliseconds, in seconds: "1.25–2.40 s". */
export function secsSpan(fromMs, toMs, digits = 2) {
  return `${num(fromMs / 1000, digits)}–${num(toMs / 1000, digits)} s`;
}

/** A fraction as a percentage: percent(0.25) -> "25 %"; DASH when missing. */
export function percent(x, digits = 0) { return isNumber(x) ? `${(x * 100).toFixed(digits)} %` : DASH; }

/** With its sign, "+" for a positive value: signed(1.25) -> "+1.3", "-0.4"; DASH when missing. */
export function signed(x, digits = 1) { return isNumber(x) ? `${x > 0 ? '+' : ''}${x.toFixed(digits)}` : DASH; }

/** A p value as papers print it: "0.012", "< 0.001"; DASH when missing. */
export function pValue(p) {
  if (!isNumber(p)) return DASH;
  return p < 0.001 ? '< 0.001' : p.toFixed(3);
}

/** Radians in degrees (a number). */
export function degrees(rad) { return rad * RAD2DEG; }

// ------------------------------------------------------------ clocks and ages

/** Elapsed milliseconds as m:ss.t (h:mm:ss beyond an hour): clock(83400) -> "1:23.4". */
export function clock(ms) {
  const tenths = Math.max(0, Math.floor(ms / 100));
  const t = tenths % 10;
  const s = Math.floor(tenths / 10) % 60;
  const m = Math.floor(tenths / 600) % 60;
  const hours = Math.floor(tenths / 36000);
  const ss = pad2(s);
  return hours ? `${hours}:${pad2(m)}:${ss}` : `${m}:${ss}.${t}`;
}

/** Seconds left as m:ss, the minutes unbounded: countdown(125.7) -> "2:05". */
export function countdown(s) {
  const m = Math.floor(s / 60);
  const r = Math.floor(s % 60);
  return `${m}:${pad2(r)}`;
}

/** How long ago, coarsely, from seconds: "42 s", "3 min", "2 h" (rounded down). */
export function age(s) {
  if (s < 60) return `${Math.floor(s)} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min`;
  return `${Math.floor(s / 3600)} h`;
}

// ------------------------------------------------------------ dates

/** An ISO date and time in the browser's locale; timeStyle 'medium' shows the seconds
 *  too; DASH when missing or unreadable. */
export function dateTime(iso, timeStyle = 'short') {
  if (!iso) return DASH;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? DASH : d.toLocaleString([], { dateStyle: 'medium', timeStyle });
}

/** An ISO date (and time) as a date in the browser's locale; DASH when missing or unreadable. */
export function date(iso) {
  if (!iso) return DASH;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? DASH : d.toLocaleDateString([], { dateStyle: 'medium' });
}

/** An ISO timestamp as the server wrote it, to the minute: "2026-05-04 13:07" ('' for none). */
export function stamp(iso) {
  return iso ? iso.slice(0, 16).replace('T', ' ') : '';
}

// ------------------------------------------------------------ words

/** "smartwatch" -> "Smartwatch", "real_robot" -> "Real robot": interface and course
 *  names are lower-case identifiers. */
export function title(name) {
  const s = String(name ?? '');
  return s ? s[0].toUpperCase() + s.slice(1).replace(/[_-]/g, ' ') : s;
}

/** A count with its noun: plural(1, 'pin') -> "1 pin", plural(3, 'pin') -> "3 pins";
 *  `many` for an irregular plural. */
export function plural(n, word, many = `${word}s`) {
  return `${n} ${n === 1 ? word : many}`;
}
