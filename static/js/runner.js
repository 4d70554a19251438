// The participant runner: works from the server's stored plan, presents each unanswered item
// with the module of its kind, and hands every answer to the outbox (IndexedDB first, then the
// server, in order, retried until acknowledged).

import { announce } from "./announce.js";
import { makeTranslator } from "./i18n.js";
import { EventLog, TrialMarks, navigationType, newKey, watchPage } from "./interruptions.js";
import { MediaCache, newPlaybackLog, playClip, roleOf } from "./media.js";
import { Outbox } from "./outbox.js";
import { showOverlay } from "./overlays.js";
import { pauses, watchVisibility } from "./pauses.js";
import { enterFullscreen, touchOnly, unmet, watchFullscreen } from "./requirements.js";
import { measure, shownMbps, verdict } from "./speed.js";
import { minutesLeft, msLeft } from "./timelimit.js";
import { CARD_WIDTH_MM, degreesToPx, measureBlindSpot, measureCard } from "./viewing_distance.js";
import { h, paragraphs } from "./kinds/common.js";

// The module of each kind the session uses, loaded from ./kinds/<kind>.js (the kind's name in
// avlab_core/kinds/; tests/unit/test_kind_parity.py checks that both sides list the same
// kinds). Loaded before the first trial, so an offline moment later cannot miss one.
const KINDS = {};

async function loadKinds(items) {
  for (const name of new Set(items.map((i) => i.kind))) {
    if (KINDS[name]) continue;
    const module = await import(`./kinds/${name}.js`);
    if (module.name !== name) throw new Error(`kinds/${name}.js registers ${module.name}`);
    KINDS[name] = module;
  }
}
const PRELOAD_AHEAD = 4;
const VOLUME_KEY = "avlab-volume";

const config = JSON.parse(document.getElementById("avlab-config").textContent);
const t = makeTranslator(config.strings);
const stage = document.getElementById("stage");
const progressLabel = document.getElementById("progress");
const progressFill = document.getElementById("progress-fill");
const saveStatus = document.getElementById("save-status");

const video = h("video", { playsinline: true, preload: "auto", id: "player-video" });
const audio = h("audio", { preload: "auto", id: "player-audio" });
const cache = new MediaCache();
const tracks = new Map();
let doc = null;
let lastAck = null;
let otherTab = false;
let currentSeq = null;
const marks = new TrialMarks(config.token);
let trialStart = 0; // performance.now() when the item on screen was shown
let overlays = 0; // numbers the overlays' message ids
watchVisibility(pauses);
document.documentElement.classList.toggle("touch-only", touchOnly());

function api(path, options = {}) {
  return fetch(`${config.api}${path}`, {
    ...options,
    headers: { "X-Avlab-Token": config.token, "Content-Type": "application/json",
      ...(options.headers || {}) },
    credentials: "same-origin",
  });
}

// Set once the time-over page is up: an answer refused after the limit may arrive while the
// runner is already on the next trial or the completion page, and nothing may replace it.
let ended = false;

function setPhase(phase, seq = "") {
  if (otherTab || ended) return;
  document.body.dataset.phase = phase;
  document.body.dataset.seq = String(seq);
}

function mount(node) {
  // Once another tab has this session, this page shows only that message.
  if (!otherTab && !ended) stage.replaceChildren(node);
}

let wasOffline = false;

function showSaveState({ pending, offline, error }) {
  // The line is not live (it changes with every answer, often during playback): only losing
  // the connection and getting it back are said.
  if (offline !== wasOffline) announce(t(offline ? "live.offline" : "live.online"));
  wasOffline = offline;
  saveStatus.classList.toggle("offline", offline);
  saveStatus.classList.toggle("pending", pending > 0);
  saveStatus.dataset.pending = String(pending);
  if (error) saveStatus.textContent = t("status.error", { message: error });
  else if (offline) {
    saveStatus.textContent = `${t("status.offline")} ${pending > 0 ? t("status.pending", { n: pending }) : ""}`;
  }
  else if (pending > 0) saveStatus.textContent = t("status.pending", { n: pending });
  else saveStatus.textContent = t("status.saved");
}

const outbox = new Outbox({
  name: `avlab-outbox-${config.token}`,
  send: (body) => api("/answers", { method: "POST", body: JSON.stringify(body) }),
  onChange: showSaveState,
  onAck: (entry, body, status) => {
    if (status < 300) lastAck = body;
    if (body && body.error === "out_of_order") refreshFromServer();
    // The study was archived (or closed) meanwhile: the page says so in the study's language.
    if (body && body.error === "study_closed") window.location.reload();
    // The session's time limit passed (the server's clock): nothing more is stored.
    if (body && body.error === "time_limit_passed") timedOut();
  },
});

const events = new EventLog(new Outbox({
  name: `avlab-events-${config.token}`,
  send: (body) => api("/events", { method: "POST", body: JSON.stringify(body) }),
}), () => currentSeq);

function volume() {
  const stored = Number(localStorage.getItem(VOLUME_KEY));
  return stored > 0 && stored <= 1 ? stored : 1;
}

function setVolume(value) {
  try { localStorage.setItem(VOLUME_KEY, String(value)); } catch (err) { /* private mode */ }
  for (const el of [video, audio]) el.volume = value;
}

async function refreshFromServer() {
  const response = await api("/session");
  if (response.ok) {
    doc = await response.json();
    await loadKinds(doc.items);
  }
  return doc;
}

function blockOf(id) {
  return doc.blocks.find((b) => b.id === id);
}

function updateFill() {
  const done = doc.items.filter((i) => i.answered).length;
  progressFill.style.width = `${Math.round((100 * done) / Math.max(1, doc.items.length))}%`;
}

function updateProgress(item) {
  const block = blockOf(item.block);
  if (item.practice) progressLabel.textContent = t("trial.practice");
  else if (block && block.counts_progress && block.count == null) {
    progressLabel.textContent = t("trial.number", { n: item.position + 1 });
  } else if (block && block.counts_progress) {
    progressLabel.textContent = t("trial.progress", { n: item.position + 1, total: block.count });
  } else progressLabel.textContent = block && block.title ? block.title : "";
  updateFill();
}

function clipsOf(item) {
  if (item.clips) return item.clips;
  if (item.sides) return item.sides.flatMap((s) => s.clips);
  return [];
}

function preloadFrom(index) {
  const upcoming = doc.items.slice(index, index + PRELOAD_AHEAD).flatMap(clipsOf);
  cache.preload(upcoming.map((c) => c.url));
  for (const clip of upcoming) if (clip.track_url) loadTrack(clip.track_url).catch(() => {});
}

function loadTrack(url) {
  if (!tracks.has(url)) {
    const p = fetch(url).then((r) => { if (!r.ok) throw new Error(`HTTP ${r.status}`); return r.json(); });
    p.catch(() => tracks.delete(url));
    tracks.set(url, p);
  }
  return tracks.get(url);
}

// --- the screen and clip playback -----------------------------------------------------------

let screenEl = null;
let headModule = null;
let head = null;

function screen() {
  screenEl = h("div", { class: "screen", id: "screen" });
  return screenEl;
}

/** A modal overlay with a message and one button; `onClick` runs inside the click (a user
 * gesture: fullscreen, play), then the overlay closes. Resolves when it has. */
function overlay({ id, message, button: [buttonId, label], onClick = async () => {} }) {
  overlays += 1;
  const text = h("p", { id: `overlay-text-${overlays}`, text: message });
  const button = h("button", { class: "primary", type: "button", id: buttonId }, label);
  const box = h("div", { class: "overlay page-overlay", role: "alertdialog", "aria-modal": "true",
    "aria-labelledby": text.id, id }, text, button);
  const close = showOverlay(box, pauses);
  return new Promise((resolve) => {
    button.addEventListener("click", async () => { await onClick(); close(); resolve(); }, { once: true });
  });
}

function waitForGesture(message) {
  return overlay({ id: "autoplay-overlay", message, button: ["unblock", t("media.continue")] });
}

async function theHead() {
  if (!headModule) headModule = await import("./talking_head.js");
  if (!head) {
    head = headModule.createTalkingHead(h("div", { class: "head" }),
      { ariaLabel: doc.head_name || t("head.name") });
  }
  return head;
}

async function headFor(clip) {
  const th = await theHead();
  return { head: th, track: await loadTrack(clip.track_url) };
}

async function playSequence(clips, log, opts = {}) {
  // In a trial with the talking head the head stays on screen through the other speaker's
  // (the learner's) audio-only turns, listening, instead of leaving a black panel.
  const withHead = clips.some((c) => c.type === "head");
  for (const clip of clips) {
    if (ended) return; // the time is over: nothing more plays
    let el = clip.type === "video" ? video : audio;
    let follow = null;
    screenEl.replaceChildren();
    if (clip.type === "video") screenEl.append(video);
    else if (clip.type === "head") {
      const { head: th, track } = await headFor(clip);
      th.load(track);
      screenEl.append(th.container || th.element || th.root, audio);
      follow = (mediaEl) => th.follow(mediaEl);
      el = audio;
    } else if (withHead) {
      const th = await theHead();
      screenEl.append(th.container, audio);
      // A neutral rest, not the loaded track's expression: the learner's turn must not show
      // the emotion the tutor is about to answer with (nor the previous trial's).
      th.listen({ neutral: true });
    } else {
      screenEl.append(h("div", { class: "listening", "aria-hidden": "true", text: "♪" }), audio);
    }
    if (clip.target) {
      const seq = currentSeq;
      el.addEventListener("playing", () => {
        marks.exposure(seq);
        if (opts.onTargetStart) opts.onTargetStart();
      }, { once: true });
    }
    // Every clip plays into the trial's log: each gets its entry in log.clips (playback.csv)
    // and its stalls count in the answer's (issue 19); a kind's `opts.role(clip)` names the
    // entries (a pairwise side, a discrimination interval), else "context" and "target".
    await playClip(el, clip, {
      cache, log, head: follow, role: opts.role ? opts.role(clip) : roleOf(clip), play: opts.play,
      onBlocked: () => { events.report("autoplay_blocked", { url: clip.url }); return waitForGesture(t("media.autoplay")); },
      onRetry: (attempt, err) => events.report("media_retry", { attempt, url: clip.url, message: String(err) }),
    });
  }
}

function stopMedia() {
  for (const el of [video, audio]) { try { el.pause(); } catch (err) { /* nothing playing */ } }
}

function mediaProblem(err) {
  events.report("media_error", { message: String(err && err.message || err) });
  const box = h("p", { class: "problem", role: "alert", id: "media-problem", text: t("media.problem") });
  (screenEl || stage).append(box);
}

let currentLog = null;

function context(item) {
  currentSeq = item.seq;
  marks.begin(item.seq);
  trialStart = pauses.now();
  pauses.forget(trialStart); // earlier pauses belong to earlier trials
  return {
    item, block: blockOf(item.block), t, screen, mount,
    newLog: () => { currentLog = newPlaybackLog(); return currentLog; },
    play: playSequence, stopMedia, mediaProblem, volume, setVolume, audio,
    // The live status line: a kind says "playing" and "you can answer", nothing else.
    announce: (key) => announce(t(key)),
  };
}

document.addEventListener("visibilitychange", () => {
  if (currentLog) currentLog.events.push({ t: performance.now(), type: `tab_${document.visibilityState}` });
});

// --- flow -----------------------------------------------------------------------------------

async function queue(item, body) {
  // The server refuses a second answer to a trial anyway; this keeps the page honest too.
  if (otherTab) throw new Error("this session is open in another tab");
  item.answered = true;
  const mark = marks.take(item.seq);
  const full = { ...body, idempotency_key: newKey(), seq: item.seq };
  const block = blockOf(item.block);
  if (!block || block.plays_media) {
    Object.assign(full, mark);
    // Hidden or under an overlay during the trial is an interruption too (pauses.js).
    if (pauses.interrupted(trialStart)) full.interrupted = true;
  }
  await outbox.add({ key: full.idempotency_key, seq: item.seq, body: full });
}

/** Wait until the server has every answer, then read the session again: after a hearing
 * check's attempt (graded on the server), after each answer of an adaptive block (the server
 * decides the next level and gives only the next item's clip). */
async function settle(message = "hearing.checking") {
  setPhase("settling");
  mount(h("div", { class: "intro", id: "settling" }, h("p", { text: t(message) })));
  announce(t(message));
  while (outbox.pending > 0) {
    await outbox.flush();
    if (outbox.pending > 0) await new Promise((r) => setTimeout(r, 1000));
  }
  return refreshFromServer();
}

function feedback(item, body) {
  const block = blockOf(item.block);
  const right = body.response === item.expected;
  const expected = (block.choices || []).find((c) => c.id === item.expected);
  setPhase("feedback", item.seq);
  return new Promise((resolve) => {
    const text = right ? t("feedback.correct") : t("feedback.wrong", { label: expected ? expected.label : item.expected });
    const button = h("button", { class: "primary", type: "button", id: "feedback-next",
      "aria-describedby": "feedback-text" }, t("feedback.next"));
    mount(h("div", { class: "intro", id: "feedback" },
      h("p", { class: right ? "ok big-text" : "problem big-text", id: "feedback-text", text }), button));
    announce(text);
    button.focus();
    button.addEventListener("click", () => resolve(), { once: true });
  });
}

function minutesSince(iso) {
  return iso ? Math.max(0, Math.round((Date.now() - Date.parse(iso)) / 60000)) : 0;
}

function pause(item, block) {
  setPhase("break", item.seq);
  const began = performance.now();
  return new Promise((resolve) => {
    const button = h("button", { class: "primary", type: "button", id: "break-continue",
      "aria-describedby": "break-text" }, t("break.continue"));
    mount(h("div", { class: "intro", id: "break" },
      h("h1", { text: t("break.heading") }),
      h("p", { id: "break-text", text: t("break.text", { done: item.position, total: block.count, minutes: minutesSince(doc.started_at) }) }),
      button));
    button.focus();
    button.addEventListener("click", () => {
      events.report("break", { seconds: Math.round((performance.now() - began) / 100) / 10 }, item.seq);
      resolve();
    }, { once: true });
  });
}

function needsBreak(item, previous) {
  const block = blockOf(item.block);
  return Boolean(block && block.breaks && !item.practice && previous && previous.block === item.block
    && !previous.practice && item.position > 0 && item.position % block.breaks === 0);
}

// A page that ends the session early (the screen-out, the time limit): the definition's
// message, or the recruiting service's code and return address.
function endPage(page, { id, phase, heading, text }) {
  stopMedia();
  const so = page || {};
  setPhase(phase);
  progressFill.style.width = "100%";
  mount(h("div", { class: "intro", id, role: "alert" },
    h("h1", { text: t(heading) }),
    h("p", { text: so.message || t(text) }),
    so.code ? h("p", {}, `${t("screen_out.code")} `,
      h("strong", { class: "code", id: `${id}-code`, text: so.code })) : null,
    so.redirect_url ? h("p", {}, h("a", { href: so.redirect_url, id: `${id}-link`, text: t("screen_out.return") })) : null));
  // As at the end of a completed study: back to the recruiting service after a moment.
  if (so.redirect_url) setTimeout(() => { window.location.href = so.redirect_url; }, 3000);
}

function screenOut(reasonKey) {
  endPage(doc.screen_out, { id: "screen-out", phase: "screened-out", heading: "screen_out.heading", text: reasonKey });
}

let timeOver = false;

/** The server refused an answer after the time limit (or said the session timed out). */
function timedOut() {
  if (timeOver) return;
  timeOver = true;
  // Nothing is left to count down or to save: the refused answer is the end, not an error.
  document.getElementById("time-left")?.remove();
  saveStatus.hidden = true;
  endPage(doc.timed_out, { id: "timed-out", phase: "timed-out", heading: "timed_out.heading", text: "timed_out.text" });
  ended = true;
}

/** Show the minutes left when the study asks; at zero, ask the server whether time is over. */
function watchTimeLimit() {
  const loadedAt = performance.now();
  const secondsLeft = doc.time_left_s;
  if (secondsLeft === null || secondsLeft === undefined) return;
  const req = doc.requirements || {};
  const label = req.show_time_left ? h("span", { id: "time-left", class: "time-left" }) : null;
  if (label) saveStatus.before(label);
  const tick = () => {
    if (timeOver) return;
    const minutes = minutesLeft(secondsLeft, loadedAt, performance.now());
    if (label) label.textContent = t("timed_out.left", { minutes });
    const ms = msLeft(secondsLeft, loadedAt, performance.now());
    if (ms > 0) { setTimeout(tick, Math.min(ms, 15000)); return; }
    // The server decides (from the session's stored start): it marks the session timed out.
    api("/session").then((r) => (r.ok ? r.json() : null)).then((fresh) => {
      if (fresh && fresh.status === "timed_out") timedOut();
      // The clocks differ by a little: a session still going is asked again soon.
      else if (fresh && fresh.status === "started") setTimeout(tick, 15000);
    }).catch(() => setTimeout(tick, 15000));
  };
  tick();
}

/**
 * Before the first trial of a study with `requirements.min_mbps`: download one of its clips,
 * record the speed (a `connection_speed` event), and below the minimum warn (go on) or
 * refuse (try again), as `slow_connection` says. A failed download measures nothing and the
 * study goes on (its media errors are reported as they come).
 */
async function checkSpeed() {
  const req = doc.requirements || {};
  const probe = doc.speed_probe;
  if (!req.min_mbps || !probe) return;
  const refuse = req.slow_connection === "refuse";
  for (;;) {
    setPhase("speed");
    mount(h("div", { class: "intro", id: "speed-check" }, h("p", { text: t("speed.checking") })));
    const result = await measure(probe.url);
    const state = verdict(result.mbps, req.min_mbps);
    await events.report("connection_speed", {
      mbps: result.mbps, bytes: result.bytes, ms: Math.round(result.ms), clip: probe.clip,
      min_mbps: req.min_mbps, verdict: state,
    });
    if (state !== "slow") return;
    const values = { mbps: result.mbps, min: req.min_mbps };
    await new Promise((resolve) => {
      const button = refuse
        ? h("button", { class: "primary", type: "button", id: "speed-again" }, t("requirements.again"))
        : h("button", { class: "primary", type: "button", id: "speed-continue" }, t("speed.continue"));
      mount(h("div", { class: "intro", id: "speed-slow", role: "alert" },
        h("h1", { text: t("speed.heading") }),
        h("p", { text: t(refuse ? "speed.refuse" : "speed.warn", { mbps: shownMbps(values.mbps), min: values.min }) }),
        button));
      button.focus();
      button.addEventListener("click", () => resolve(), { once: true });
    });
    if (!refuse) return;
  }
}

/**
 * Before the first trial of a study with `requirements.viewing_distance` (after the start
 * button, so in the fullscreen the study runs in): the card, then the blind spot with method
 * blind_spot. The server computes and stores the estimate from the measures; a measure it
 * refuses (a card not resized, a press at the start) is taken again. Once per session.
 */
async function checkViewingDistance() {
  const wanted = (doc.requirements || {}).viewing_distance;
  if (!wanted || doc.viewing) return;
  let problem = null;
  for (;;) {
    setPhase("viewing");
    if (problem) {
      await new Promise((resolve) => {
        const again = h("button", { class: "primary", type: "button", id: "viewing-again" }, t("viewing.again"));
        mount(h("div", { class: "intro", id: "viewing-problem", role: "alert" },
          h("p", { class: "problem", text: t("viewing.refused", { message: problem }) }), again));
        again.focus();
        again.addEventListener("click", () => resolve(), { once: true });
      });
    }
    const measures = { card_width_px: await measureCard({ t, mount, touch: touchOnly() }) };
    if (wanted.method === "blind_spot") {
      measures.blind_spot_px = await measureBlindSpot({ t, mount, touch: touchOnly(),
        pxPerMm: measures.card_width_px / CARD_WIDTH_MM, repetitions: wanted.repetitions });
    }
    mount(h("div", { class: "intro", id: "viewing-saving" }, h("p", { text: t("viewing.saving") })));
    let response;
    try {
      response = await api("/viewing_distance", { method: "POST", body: JSON.stringify(measures) });
    } catch (err) {
      problem = t("status.offline"); // no connection: measured again once it is back
      continue;
    }
    const body = await response.json().catch(() => ({}));
    if (response.ok) { doc.viewing = body; return; }
    // The study was archived meanwhile: the page says so in the study's language.
    if (body.error === "study_closed") { window.location.reload(); return; }
    problem = body.message || `HTTP ${response.status}`;
  }
}

/**
 * Size the area clips play in to `viewing_distance.video_width_deg` of visual angle at the
 * stored estimate (CSS: `.sized-screen`), no wider than the page allows; report the size
 * (a `video_size` event: `fits` false when the page was too narrow for it).
 */
function sizeVideo() {
  const wanted = (doc.requirements || {}).viewing_distance;
  const px = wanted && wanted.video_width_deg ? degreesToPx(wanted.video_width_deg, doc.viewing) : null;
  if (!px) return;
  const shown = Math.round(px * 10) / 10;
  document.documentElement.style.setProperty("--screen-width", `${shown}px`);
  document.body.classList.add("sized-screen");
  const style = getComputedStyle(stage);
  const room = stage.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
  events.report("video_size", {
    video_width_deg: wanted.video_width_deg, px: shown, room_px: Math.round(room), fits: px <= room,
  });
}

async function checkRequirements() {
  let reported = false;
  for (;;) {
    const problems = unmet(doc.requirements, t);
    if (!problems.length) return;
    if (!reported) {
      reported = true;
      events.report("requirements_not_met", { failed: problems.map(([k]) => k.replace("requirements.", "")) });
    }
    const so = doc.screen_out || {};
    setPhase("requirements");
    await new Promise((resolve) => {
      const again = h("button", { class: "primary", type: "button", id: "requirements-again" }, t("requirements.again"));
      mount(h("div", { class: "intro", id: "requirements", role: "alert" },
        h("h1", { text: t("requirements.heading") }),
        h("ul", {}, ...problems.map(([k, v]) => h("li", { text: t(k, v) }))),
        so.code ? h("p", {}, `${t("screen_out.code")} `,
          h("strong", { class: "code", id: "screen-out-code", text: so.code })) : null,
        again));
      again.addEventListener("click", () => resolve(), { once: true });
    });
  }
}

let fullscreenWanted = false;

function fullscreenLeft() {
  if (!fullscreenWanted || otherTab) return;
  events.report("fullscreen_exit");
  if (document.getElementById("fullscreen-back")) return;
  overlay({ id: "fullscreen-overlay", message: t("fullscreen.left"),
    button: ["fullscreen-back", t("fullscreen.back")], onClick: enterFullscreen });
}

function intro(block, { resumed, practiceDone, retry }) {
  setPhase("intro");
  return new Promise((resolve) => {
    const button = h("button", { class: "primary", type: "button", id: "begin",
      "aria-describedby": "intro-text" }, t("block.begin"));
    mount(h("div", { class: "intro" },
      block.title ? h("h1", { text: block.title }) : null,
      h("div", { id: "intro-text" },
        resumed ? h("p", { class: "muted", text: t("resume.text") }) : null,
        practiceDone ? h("p", { text: t("trial.practice_done") }) : null,
        retry ? h("p", { class: "problem", id: "hearing-retry", text: t("hearing.retry") }) : null,
        block.instructions
          ? h("div", { class: "prose" }, ...paragraphs(block.instructions).map((p) => h("p", { text: p })))
          : null),
      button));
    button.focus();
    button.addEventListener("click", () => resolve(), { once: true });
  });
}

async function unlockAudio() {
  // Inside the click: start both reused elements once (muted), and resume an AudioContext, so
  // that later plays are allowed to make sound (iOS Safari, Chrome's autoplay policy).
  try {
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (Ctx) { const ac = new Ctx(); await ac.resume(); }
  } catch (err) { /* no Web Audio: the media elements are what matters */ }
  const first = doc.items.flatMap(clipsOf)[0];
  for (const el of [video, audio]) {
    try {
      if (first) el.src = first.url;
      el.muted = true;
      await el.play();
      el.pause();
    } catch (err) { /* blocked or unsupported type: the per-clip fallback handles it */ }
    el.muted = false;
  }
}

/** The start screen's advice: headphones only when a block needs them (a headphone screen
 * fails over loudspeakers), and "tap" rather than "press" on a touch device. */
function startText() {
  const headphones = doc.blocks.some((b) => b.needs_headphones);
  return `${t(headphones ? "start.sound_headphones" : "start.sound_any")} ${t(touchOnly() ? "start.tap" : "start.press")}`;
}

function startScreen(resumed) {
  setPhase("start");
  return new Promise((resolve) => {
    const button = h("button", { class: "primary big", type: "button", id: "start",
      "aria-describedby": "start-text" }, t("start.button"));
    mount(h("div", { class: "intro" },
      h("h1", { text: t("start.heading") }),
      h("div", { id: "start-text" },
        resumed ? h("p", { class: "muted", text: t("resume.text") }) : null,
        h("p", { id: "start-sound", text: startText() })),
      button));
    button.focus();
    button.addEventListener("click", async () => {
      button.disabled = true;
      if (doc.requirements && doc.requirements.fullscreen) {
        fullscreenWanted = true;
        await enterFullscreen();
      }
      await unlockAudio();
      resolve();
    }, { once: true });
  });
}

async function finish() {
  setPhase("finishing");
  progressFill.style.width = "100%";
  mount(h("div", { class: "intro", id: "finishing" }, h("p", { text: t("complete.waiting") })));
  while (outbox.pending > 0) {
    await outbox.flush();
    if (outbox.pending > 0) await new Promise((r) => setTimeout(r, 1000));
  }
  if (ended) return; // the last answer came after the time limit: refused, not complete
  let completion = lastAck && lastAck.completion;
  if (!completion) {
    const fresh = await refreshFromServer();
    completion = fresh && fresh.completion;
  }
  completion = completion || {};
  setPhase("complete");
  mount(h("div", { class: "intro", id: "complete" },
    h("h1", { text: t("complete.heading") }),
    h("p", { text: completion.message || t("complete.text") }),
    completion.code ? h("p", {}, `${t("complete.code")} `,
      h("strong", { class: "code", id: "completion-code", text: completion.code })) : null,
    completion.redirect_url ? h("p", { class: "muted", text: t("complete.redirect") }) : null));
  if (completion.redirect_url) setTimeout(() => { window.location.href = completion.redirect_url; }, 3000);
}

function guardOtherTabs() {
  if (!("BroadcastChannel" in window)) return;
  const channel = new BroadcastChannel(`avlab-${config.token}`);
  channel.onmessage = (event) => {
    if (event.data === "hello") channel.postMessage("here");
    if (event.data === "here" && !otherTab) {
      events.report("second_tab");
      otherTab = true;
      stopMedia();
      document.body.dataset.phase = "other-tab";
      stage.replaceChildren(h("div", { class: "intro", role: "alert", id: "other-tab" },
        h("p", { text: t("other_tab") })));
    }
  };
  channel.postMessage("hello");
}

function firstUnanswered() {
  return doc.items.findIndex((i) => !i.answered);
}

async function run() {
  await events.outbox.open();
  guardOtherTabs();
  watchPage(events);
  watchFullscreen(fullscreenLeft);
  await outbox.open();
  const response = await api("/session");
  if (!response.ok) {
    const body = await response.json().catch(() => ({}));
    mount(h("div", { class: "intro", role: "alert" }, h("p", { text: body.message || t("error.back") })));
    return;
  }
  doc = await response.json();
  await loadKinds(doc.items);
  setVolume(volume());
  if (doc.status === "screened_out") { screenOut("screen_out.hearing"); return; }
  if (doc.status === "timed_out") { timedOut(); return; }
  watchTimeLimit();
  const pending = outbox.pendingSeqs();
  for (const item of doc.items) if (pending.has(item.seq)) item.answered = true;
  outbox.flush();
  events.outbox.flush();
  let index = firstUnanswered();
  updateFill();
  const how = navigationType();
  // Awaited one by one, so that events of the same moment keep their order.
  if (how === "reload") await events.report("reload", {}, index >= 0 ? doc.items[index].seq : null);
  if (how === "back_forward") await events.report("back", {}, index >= 0 ? doc.items[index].seq : null);
  if (index < 0) { await finish(); return; }
  const resumed = index > 0;
  if (resumed) await events.report("resumed", { answered: index }, doc.items[index].seq);
  const mark = marks.resumeAt(doc.items[index].seq);
  if (mark && mark.exposures > 0) {
    await events.report("partial_play", { exposures: mark.exposures }, doc.items[index].seq);
  }
  await checkRequirements();
  // Measured before preloading starts (which would share the connection), once per session:
  // a resumed session was measured before its first trial.
  if (!resumed) await checkSpeed();
  preloadFrom(index);
  await startScreen(resumed);
  await checkViewingDistance();
  sizeVideo();
  let previous = index > 0 ? doc.items[index - 1] : null;
  let firstShown = true;
  let retry = false;
  while (index < doc.items.length) {
    if (ended) return;
    const item = doc.items[index];
    const block = blockOf(item.block);
    const newBlock = !previous || previous.block !== item.block;
    const practiceDone = previous && previous.block === item.block && previous.practice && !item.practice;
    if (newBlock || practiceDone || retry) {
      await intro(block, { resumed: firstShown && resumed, practiceDone, retry });
    } else if (needsBreak(item, previous)) {
      await pause(item, block);
    }
    firstShown = false;
    retry = false;
    preloadFrom(index + 1);
    updateProgress(item);
    const module = KINDS[item.kind];
    if (module.presentBlock) {
      // A kind that asks its block's items on one page (the questionnaire).
      const group = [];
      while (index < doc.items.length && doc.items[index].block === item.block && doc.items[index].kind === item.kind) {
        if (!doc.items[index].answered) group.push(doc.items[index]);
        index += 1;
      }
      setPhase("questions", item.seq);
      const answers = await module.presentBlock(context(item), group);
      for (const [it, body] of answers) await queue(it, body);
      previous = group[group.length - 1] || item;
      continue;
    }
    setPhase("trial", item.seq);
    const body = await module.present(context(item));
    await queue(item, body);
    if (item.practice && item.expected !== undefined && block.feedback) await feedback(item, body);
    previous = item;
    index += 1;
    const next = doc.items[index];
    if (block.adaptive) {
      // The track moves on this answer's correctness, decided on the server: the next item's
      // clip is known once the answer is stored (offline, the page waits here).
      await settle("adaptive.waiting");
      index = firstUnanswered();
      if (index < 0) break;
      continue;
    }
    if (block.graded_attempts && item.attempt && !(next && next.attempt === item.attempt)) {
      // The attempt is over: the server grades it and drops or keeps the next attempt.
      const fresh = await settle();
      if (fresh.status === "screened_out") { screenOut("screen_out.hearing"); return; }
      index = firstUnanswered();
      if (index < 0) break;
      retry = doc.items[index].block === item.block;
    }
  }
  await finish();
}

run().catch((err) => {
  console.error(err);
  if (document.body.dataset.phase !== "other-tab") {
    document.body.dataset.phase = "error";
    mount(h("div", { class: "intro", role: "alert" }, h("p", { text: `${t("error.back")} (${err.message || err})` })));
  }
});
