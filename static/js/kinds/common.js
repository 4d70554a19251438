// Pieces shared by the trial kinds: elements, the answer clock, keyboard choice.

/** Create an element with attributes and children. */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") el.className = v;
    else if (k === "text") el.textContent = v;
    else if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) if (c !== null && c !== undefined) el.append(c);
  return el;
}

/** The clock of one answer: RT from the moment answering is allowed, in performance.now(). */
export class AnswerClock {
  constructor() {
    this.presentedAt = new Date().toISOString();
    this.allowedAt = null;
  }
  allow() {
    if (this.allowedAt === null) this.allowedAt = performance.now();
  }
  /** RT of an input event (event.timeStamp shares performance.now()'s clock). */
  rt(event) {
    const at = event && event.timeStamp ? event.timeStamp : performance.now();
    return Math.max(0, Math.round((at - this.allowedAt) * 10) / 10);
  }
}

/**
 * Wait for one of the buttons to be chosen by click/tap or by its key.
 * Resolves {value, event}; the buttons are disabled at the first choice (no double answers).
 */
export function waitForChoice(buttons) {
  return new Promise((resolve) => {
    let done = false;
    const finish = (value, event) => {
      if (done) return;
      done = true;
      document.removeEventListener("keydown", onKey);
      for (const b of buttons) b.el.disabled = true;
      const chosen = buttons.find((b) => b.value === value);
      if (chosen) chosen.el.classList.add("chosen");
      resolve({ value, event });
    };
    const onKey = (event) => {
      if (event.repeat || event.ctrlKey || event.metaKey || event.altKey) return;
      const b = buttons.find((x) => x.key && x.key.toLowerCase() === event.key.toLowerCase());
      if (b && !b.el.disabled) { event.preventDefault(); finish(b.value, event); }
    };
    for (const b of buttons) b.el.addEventListener("click", (event) => finish(b.value, event));
    document.addEventListener("keydown", onKey);
  });
}

/** Resolve after `seconds` with "timeout", updating a countdown label; returns {promise, cancel}. */
export function timeLimit(seconds, label, t) {
  let timer = null;
  let cancel = () => {};
  const promise = new Promise((resolve) => {
    const end = performance.now() + seconds * 1000;
    const tick = () => {
      const left = Math.max(0, Math.ceil((end - performance.now()) / 1000));
      if (label) label.textContent = t("trial.time_left", { n: left });
      if (left <= 0) { resolve({ value: null, timedOut: true }); return; }
      timer = setTimeout(tick, 200);
    };
    cancel = () => clearTimeout(timer);
    tick();
  });
  return { promise, cancel: () => cancel() };
}
