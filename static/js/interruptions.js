// Interruptions: what happened to a session besides its answers (reload, Back, hidden tab,
// fullscreen exit, second tab, offline/online, media errors, partial plays), reported to the
// server as client events, and the per-trial marks that give each answer `exposures` and
// `interrupted`.
//
// Events go through their own Outbox (IndexedDB first, retried until acknowledged, each with
// a key the server stores once), so an "offline" event is delivered when the network is back
// and nothing reported just before a reload is lost.

/** Return a fresh random key (letters and digits). */
export function newKey() {
  return crypto.randomUUID ? crypto.randomUUID().replace(/-/g, "")
    : Array.from(crypto.getRandomValues(new Uint8Array(16)), (b) => b.toString(16).padStart(2, "0")).join("");
}

export class EventLog {
  /**
   * @param {Outbox} outbox   an opened Outbox whose send posts to /api/events
   * @param {function} seqNow () => the sequence number of the item on screen (or null)
   */
  constructor(outbox, seqNow) {
    this.outbox = outbox;
    this.seqNow = seqNow;
    this.count = 0;
  }

  /** Queue one event; resolves once it is stored in the browser. */
  report(kind, detail = {}, seq = this.seqNow()) {
    const key = newKey();
    const body = { key, kind, seq: seq ?? null, detail, at: new Date().toISOString() };
    // The outbox sends in the order of its entries' `seq`: for events that is when they
    // happened (also across reloads), so the server stores them in that order.
    this.count += 1;
    const order = Date.now() * 1000 + (this.count % 1000);
    return this.outbox.add({ key, seq: order, body }).catch(() => {});
  }
}

/**
 * The mark of the trial under way, kept in localStorage so that it outlives a reload: how
 * often its target began to play, and whether the page was reloaded or resumed during it.
 */
export class TrialMarks {
  constructor(token) {
    this.key = `avlab-trial-${token}`;
  }

  read() {
    try { return JSON.parse(localStorage.getItem(this.key) || "null"); } catch (err) { return null; }
  }

  write(mark) {
    try { localStorage.setItem(this.key, JSON.stringify(mark)); } catch (err) { /* private mode */ }
  }

  /** A trial is shown: keep its mark if it was begun before (a reload), else start one. */
  begin(seq) {
    const mark = this.read();
    if (!mark || mark.seq !== seq) this.write({ seq, exposures: 0, interrupted: false });
  }

  /** The trial's target began to play. */
  exposure(seq) {
    const mark = this.read();
    if (mark && mark.seq === seq) { mark.exposures += 1; this.write(mark); }
  }

  /**
   * At page load: return the mark of `seq` (the first unanswered item) if that trial was under
   * way when the page went away, now flagged interrupted; clear a stale mark.
   */
  resumeAt(seq) {
    const mark = this.read();
    if (!mark) return null;
    if (mark.seq !== seq) { this.clear(); return null; }
    mark.interrupted = true;
    this.write(mark);
    return mark;
  }

  /** The trial is answered: return what its answer reports and forget the mark. */
  take(seq) {
    const mark = this.read();
    this.clear();
    if (!mark || mark.seq !== seq) return { exposures: 0, interrupted: false };
    return { exposures: mark.exposures, interrupted: Boolean(mark.interrupted) };
  }

  clear() {
    try { localStorage.removeItem(this.key); } catch (err) { /* private mode */ }
  }
}

/** Return how this page was reached: "reload", "back_forward", "navigate"... */
export function navigationType() {
  const entry = performance.getEntriesByType ? performance.getEntriesByType("navigation")[0] : null;
  return entry ? entry.type : "navigate";
}

/** Report the browser-level interruptions as they happen. */
export function watchPage(events) {
  document.addEventListener("visibilitychange", () => {
    events.report("visibility", { state: document.visibilityState });
  });
  window.addEventListener("offline", () => events.report("offline"));
  window.addEventListener("online", () => events.report("online"));
  window.addEventListener("pageshow", (event) => {
    if (event.persisted) events.report("back", { from: "cache" });
  });
  // Back inside the runner would leave the study: keep an entry to come back to and log it.
  history.pushState({ avlab: true }, "");
  window.addEventListener("popstate", () => {
    events.report("back", { stayed: true });
    history.pushState({ avlab: true }, "");
  });
}
