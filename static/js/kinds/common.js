// Pieces shared by the trial kinds: elements, the answer clock, keyboard choice.

import { replayLog } from "../media.js";
import { pauses } from "../pauses.js";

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

/** A study's text as its paragraphs: blank lines part them, and a line break inside one is a
 * space (a YAML block keeps the author's line breaks, which fall mid-sentence on a phone). */
export function paragraphs(text) {
  return String(text ?? "")
    .split(/\n\s*\n/)
    .map((p) => p.trim().replace(/\s*\n\s*/g, " "))
    .filter(Boolean);
}

/** The clock of one answer: RT from the moment answering is allowed, in performance.now(),
 * without the time the page was paused (hidden, under an overlay, waiting for media). */
export class AnswerClock {
  constructor(clock = pauses) {
    this.pauses = clock;
    this.presentedAt = new Date().toISOString();
    this.presented = clock.now();
    this.allowedAt = null;
  }
  allow() {
    if (this.allowedAt === null) this.allowedAt = this.pauses.now();
  }
  /** RT of an input event (event.timeStamp shares performance.now()'s clock), pauses out. */
  rt(event) {
    const at = eventTime(event, this.pauses);
    const from = this.allowedAt === null ? at : this.allowedAt;
    return Math.max(0, round1(at - from - this.pauses.between(from, at)));
  }
  /** The answer body's timing: rt_ms (null when the time ran out), paused_ms over the whole
   * trial, and the wall-clock span presented_at .. answered_at. */
  stamp(event, { timedOut = false } = {}) {
    const at = eventTime(event, this.pauses);
    return {
      rt_ms: timedOut ? null : this.rt(event),
      paused_ms: round1(this.pauses.between(this.presented, at)),
      presented_at: this.presentedAt,
      answered_at: new Date().toISOString(),
    };
  }
}

function eventTime(event, clock) {
  return event && event.timeStamp ? event.timeStamp : clock.now();
}

function round1(ms) {
  return Math.round(ms * 10) / 10;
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
    const start = pauses.now();
    const tick = () => {
      // Paused time (hidden, overlay, stall) does not run the limit down either.
      const now = pauses.now();
      const used = now - start - pauses.between(start, now);
      const left = Math.max(0, Math.ceil((seconds * 1000 - used) / 1000));
      if (label) label.textContent = t("trial.time_left", { n: left });
      if (left <= 0) { resolve({ value: null, timedOut: true }); return; }
      timer = setTimeout(tick, 200);
    };
    cancel = () => clearTimeout(timer);
    tick();
  });
  return { promise, cancel: () => cancel() };
}

/** The replay button, replays-left label and countdown of a trial, in one row. */
export function trialTools(t) {
  const replay = h("button", { class: "replay", type: "button", hidden: true, id: "replay" },
    t("trial.replay"));
  const replaysLeft = h("span", { class: "muted small", id: "replays-left" });
  const timer = h("span", { class: "muted small", id: "time-left" });
  return { replay, replaysLeft, timer, el: h("div", { class: "trial-tools" }, replay, replaysLeft, timer) };
}

/**
 * Play the item's clips, then wait for the answer: the shared flow of "play, then answer"
 * kinds. Answering is allowed after the target ends (or once it starts, with
 * `answer.allowed: any_time`): `allow()` is called then. The target may be replayed as often
 * as the block allows; a time limit runs from the end of playback. `answer` is a promise of
 * {value, event}; `disable()` is called once the trial is over. Resolves the answer body.
 */
export async function playAndAnswer(ctx, { tools, answer, allow, disable }) {
  const { block, item } = ctx;
  const rules = block.answer || { allowed: "after_target", replays: 0 };
  const { t } = ctx;
  const clock = new AnswerClock();
  const log = ctx.newLog();
  let replays = 0;
  const updateReplay = () => {
    const left = rules.replays - replays;
    tools.replay.hidden = left <= 0;
    tools.replaysLeft.textContent = left > 0 ? t("trial.replays_left", { n: left }) : "";
  };
  let allowed = false;
  const onAllow = () => {
    clock.allow();
    allow();
    updateReplay();
    if (!allowed) ctx.announce("live.answer");
    allowed = true;
  };
  tools.replay.addEventListener("click", async () => {
    if (replays >= rules.replays) return;
    replays += 1;
    tools.replay.disabled = true;
    updateReplay();
    // Logged as play 2, 3... of the target (playback.csv), beside the first playing.
    try { await ctx.play([item.clips[item.clips.length - 1]], replayLog(log), { play: replays + 1 }); } catch (err) { /* reported */ }
    tools.replay.disabled = false;
  });
  // The two things said during playback (the trial area is not live): it plays, then
  // answering is allowed. A replay the participant asked for says nothing.
  ctx.announce("live.playing");
  const playing = ctx.play(item.clips, log, {
    onTargetStart: rules.allowed === "any_time" ? onAllow : null,
  }).then(onAllow, (err) => {
    ctx.mediaProblem(err);
    onAllow();
  });
  await Promise.race([playing, answer]);
  let outcome;
  if (rules.time_limit_s) {
    await playing;
    const limit = timeLimit(rules.time_limit_s, tools.timer, t);
    outcome = await Promise.race([answer, limit.promise]);
    limit.cancel();
  } else {
    outcome = await answer;
  }
  disable();
  ctx.stopMedia();
  return {
    response: outcome.timedOut ? null : outcome.value,
    timed_out: Boolean(outcome.timedOut),
    ...clock.stamp(outcome.event, { timedOut: Boolean(outcome.timedOut) }),
    replays,
    playback: log,
  };
}
