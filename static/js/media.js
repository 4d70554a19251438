// Media: preloading into memory, and playing clips with a playback log.
//
// Clips are fetched whole into Blob URLs a few trials ahead, so a trial never waits on the
// network (and a short network drop goes unnoticed). One <video> and one <audio> element are
// reused for every clip: iOS Safari lets an element play with sound once a user gesture has
// started it, so the start button "blesses" these two and they stay usable.

import { pauses } from "./pauses.js";

const FETCH_TRIES = 3;

export class MediaCache {
  constructor({ concurrency = 2 } = {}) {
    this.ready = new Map();     // url -> blob URL
    this.pending = new Map();   // url -> Promise<blob URL>
    this.queue = [];
    this.active = 0;
    this.concurrency = concurrency;
  }

  /** Resolve to a URL to play: the in-memory copy when it is there. */
  async get(url) {
    if (this.ready.has(url)) return this.ready.get(url);
    return this.fetch(url).catch(() => url);
  }

  /** Start fetching urls (in order, a few at a time); errors are retried on the next get(). */
  preload(urls) {
    for (const url of urls) this.fetch(url).catch(() => {});
  }

  fetch(url) {
    if (this.ready.has(url)) return Promise.resolve(this.ready.get(url));
    if (this.pending.has(url)) return this.pending.get(url);
    const promise = new Promise((resolve, reject) => {
      this.queue.push({ url, resolve, reject });
      this.pump();
    });
    this.pending.set(url, promise);
    promise.catch(() => this.pending.delete(url));
    return promise;
  }

  pump() {
    while (this.active < this.concurrency && this.queue.length) {
      const job = this.queue.shift();
      this.active += 1;
      this.download(job.url)
        .then((blobUrl) => { this.ready.set(job.url, blobUrl); job.resolve(blobUrl); })
        .catch((err) => job.reject(err))
        .finally(() => { this.active -= 1; this.pending.delete(job.url); this.pump(); });
    }
  }

  async download(url) {
    let lastError;
    for (let attempt = 0; attempt < FETCH_TRIES; attempt += 1) {
      try {
        const response = await fetch(url, { credentials: "same-origin" });
        if (!response.ok) throw new Error(`HTTP ${response.status}`);
        return URL.createObjectURL(await response.blob());
      } catch (err) {
        lastError = err;
        await new Promise((r) => setTimeout(r, 300 * 2 ** attempt));
      }
    }
    throw lastError;
  }
}

export class MediaFailure extends Error {}

/** A fresh playback log for one trial (the fields of the export's playback columns).
 * `stalls` counts every clip's stalls (context clips stall too); `clips` has one entry per
 * clip played, in order (playback.csv). */
export function newPlaybackLog() {
  return {
    onset_lag_ms: null, played_to_end: null, stalls: 0, autoplay_blocked: false,
    media_error: null, frame_clock: null, events: [], clips: [],
  };
}

/** The media file's public name in a clip's URL: what the server maps to the clip id (the
 * page is not told clip ids, which could give a discrimination trial's answer away). */
export function clipFile(url) {
  const path = String(url || "").split(/[?#]/)[0];
  return path.slice(path.lastIndexOf("/") + 1);
}

/** A clip's entry of `log.clips`, before it plays; `play` is 1 for the trial's first playing,
 * 2, 3... for the replays the participant asked for. */
export function newClipEntry(clip, role, play = 1) {
  return {
    file: clipFile(clip.url), role, play, onset_lag_ms: null, stalls: 0, stalled_ms: 0,
    played_to_end: false, error: null,
  };
}

/** The log a replay plays into: its clips' entries join the trial's `log.clips` (each play
 * is in playback.csv), while the answer's own fields (onset, played to end, stalls) stay the
 * first playing's. */
export function replayLog(log) {
  return { ...newPlaybackLog(), clips: log.clips };
}

/** Count a stall of one clip: in its entry and in the trial's total. */
export function noteStall(log, entry) {
  entry.stalls += 1;
  log.stalls += 1;
}

/** A stall is over after `ms` milliseconds of waiting for data. */
export function noteStallEnd(entry, ms) {
  entry.stalled_ms = Math.round((entry.stalled_ms + ms) * 10) / 10;
}

/** Role names of the clips of a trial: "target" for the judged clip (or `targetRole`, a
 * pairwise side or discrimination interval), "context" for the others. */
export function roleOf(clip, targetRole = "target") {
  return clip.target ? targetRole : "context";
}

function note(log, type, extra = {}) {
  log.events.push({ t: Math.round(performance.now() * 10) / 10, type, ...extra });
}

/**
 * Play one clip on an element; resolve when it ended.
 * @param {HTMLMediaElement} el     the reused <video> or <audio> element
 * @param {object} clip              {type, url, track_url, target}
 * @param {object} opts              {cache, log, onBlocked: () => Promise<void>, head, role,
 *                                    play} (`role`: the clip's entry's role, default
 *                                    roleOf(clip); `play`: which playing, default 1)
 */
export async function playClip(el, clip, opts) {
  const { cache, log, onBlocked } = opts;
  const isTarget = Boolean(clip.target);
  const entry = newClipEntry(clip, opts.role || roleOf(clip), opts.play || 1);
  if (log.clips) log.clips.push(entry);
  let lastError = null;
  for (let attempt = 0; attempt < 3; attempt += 1) {
    const src = attempt === 0 ? await cache.get(clip.url) : `${clip.url}?retry=${attempt}`;
    try {
      await playOnce(el, src, { isTarget, log, entry, onBlocked, head: opts.head, attempt });
      return;
    } catch (err) {
      if (err instanceof BlockedForever) throw err;
      lastError = err;
      note(log, "media_retry", { attempt, message: String(err && err.message || err) });
      if (opts.onRetry) opts.onRetry(attempt, err);
    }
  }
  entry.error = String(lastError && lastError.message || lastError);
  if (isTarget) log.media_error = entry.error;
  throw new MediaFailure(String(lastError && lastError.message || lastError));
}

class BlockedForever extends Error {}

function playOnce(el, src, { isTarget, log, entry, onBlocked, head }) {
  return new Promise((resolve, reject) => {
    let started = false;
    let requestedAt = null;
    let stopHead = null;
    let stalled = null; // releases the pause clock held while the clip waits for data
    let stalledAt = null;
    const resume = () => {
      if (stalled) { stalled(); stalled = null; }
      if (stalledAt !== null) { noteStallEnd(entry, performance.now() - stalledAt); stalledAt = null; }
    };
    const cleanup = () => {
      resume();
      el.removeEventListener("ended", onEnded);
      el.removeEventListener("error", onError);
      el.removeEventListener("waiting", onWaiting);
      el.removeEventListener("playing", onPlaying);
      if (stopHead) stopHead();
    };
    const onEnded = () => {
      cleanup();
      entry.played_to_end = true;
      if (isTarget) { log.played_to_end = true; note(log, "ended"); }
      resolve();
    };
    const onError = () => {
      cleanup();
      const code = el.error ? el.error.code : "?";
      reject(new Error(`media error ${code}`));
    };
    const onWaiting = () => {
      // Every clip's stalls count (issue 19: a context clip's were lost); the "waiting"
      // events stay the target's, as its "playing" and "ended" are.
      if (started && stalledAt === null) {
        noteStall(log, entry);
        stalledAt = performance.now();
        if (isTarget) note(log, "waiting");
      }
      // Waiting for data once begun (any clip of the trial) is no time to answer in.
      if (started && !stalled) stalled = pauses.hold("stall");
    };
    const onPlaying = (event) => {
      resume();
      if (!started) {
        started = true;
        // The target's may already be the first frame's (requestVideoFrameCallback, below).
        if (entry.onset_lag_ms === null) {
          entry.onset_lag_ms = Math.round((event.timeStamp - requestedAt) * 10) / 10;
        }
        if (isTarget && log.onset_lag_ms === null && log.frame_clock !== "rvfc") {
          log.onset_lag_ms = Math.round((event.timeStamp - requestedAt) * 10) / 10;
          log.frame_clock = "playing";
        }
        if (isTarget) note(log, "playing");
      }
    };
    el.addEventListener("ended", onEnded);
    el.addEventListener("error", onError);
    el.addEventListener("waiting", onWaiting);
    el.addEventListener("playing", onPlaying);
    el.src = src;
    el.currentTime = 0;
    if (isTarget) log.played_to_end = false;
    if (isTarget && "requestVideoFrameCallback" in el && el.tagName === "VIDEO") {
      // The first presented frame's expected display time is the best onset the browser gives.
      el.requestVideoFrameCallback((now, meta) => {
        const shown = meta && meta.expectedDisplayTime ? meta.expectedDisplayTime : now;
        log.onset_lag_ms = Math.round((shown - requestedAt) * 10) / 10;
        log.frame_clock = "rvfc";
        entry.onset_lag_ms = log.onset_lag_ms; // one onset per clip: the answer's is the target's
        log.presented_frames_at_start = meta ? meta.presentedFrames : null;
      });
    }
    if (head) stopHead = head(el);
    const start = () => {
      requestedAt = performance.now();
      if (isTarget) note(log, "play_request");
      return el.play();
    };
    start().catch(async (err) => {
      if (err && err.name === "NotAllowedError") {
        if (isTarget) log.autoplay_blocked = true;
        note(log, "autoplay_blocked");
        try {
          await onBlocked();
          await start();
        } catch (again) {
          cleanup();
          reject(new BlockedForever(String(again)));
        }
      } else if (err && err.name === "AbortError") {
        // A new src interrupted this one: the error/ended handlers decide.
      } else {
        cleanup();
        reject(err);
      }
    });
  });
}
