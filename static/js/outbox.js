// The outbox: every answer is written to IndexedDB before anything else happens, then sent
// in order; an entry is deleted only after the server acknowledged it (2xx). A closed tab,
// a reload or a dropped network therefore loses nothing: the next page load sends what is left.

const RETRY_MIN_MS = 500;
const RETRY_MAX_MS = 15000;

function openDb(name) {
  return new Promise((resolve, reject) => {
    const req = indexedDB.open(name, 1);
    req.onupgradeneeded = () => req.result.createObjectStore("outbox", { keyPath: "key" });
    req.onsuccess = () => resolve(req.result);
    req.onerror = () => reject(req.error);
  });
}

function tx(db, mode, fn) {
  return new Promise((resolve, reject) => {
    const t = db.transaction("outbox", mode);
    const result = fn(t.objectStore("outbox"));
    t.oncomplete = () => resolve(result && "result" in result ? result.result : undefined);
    t.onerror = () => reject(t.error);
    t.onabort = () => reject(t.error);
  });
}

/** Storage in IndexedDB, or in memory where the browser refuses it (some private modes). */
async function openStore(name) {
  try {
    const db = await openDb(name);
    return {
      put: (entry) => tx(db, "readwrite", (s) => s.put(entry)),
      remove: (key) => tx(db, "readwrite", (s) => s.delete(key)),
      all: () => tx(db, "readonly", (s) => s.getAll()),
      persistent: true,
    };
  } catch (err) {
    const mem = new Map();
    return {
      put: async (e) => { mem.set(e.key, e); },
      remove: async (k) => { mem.delete(k); },
      all: async () => [...mem.values()],
      persistent: false,
    };
  }
}

/** Milliseconds a Retry-After header asks to wait (seconds or an HTTP date), or null. */
export function retryAfterMs(response) {
  const value = response.headers && response.headers.get ? response.headers.get("Retry-After") : null;
  if (!value) return null;
  const seconds = Number(value);
  const ms = Number.isFinite(seconds) ? seconds * 1000 : Date.parse(value) - Date.now();
  if (!Number.isFinite(ms)) return null;
  return Math.min(Math.max(ms, RETRY_MIN_MS), RETRY_MAX_MS * 4);
}

export class Outbox {
  /**
   * @param {object} options
   * @param {string} options.name   IndexedDB database name (one per participant session)
   * @param {function} options.send async (entry) => Response
   * @param {function} options.onChange (state) => void, state = {pending, offline, error}
   * @param {function} options.onAck (entry, body) => void
   */
  constructor({ name, send, onChange, onAck }) {
    this.name = name;
    this.send = send;
    this.onChange = onChange || (() => {});
    this.onAck = onAck || (() => {});
    this.entries = new Map();
    this.offline = false;
    this.error = null;
    this.delay = RETRY_MIN_MS;
    this.flushing = null;
    this.timer = null;
  }

  async open() {
    this.store = await openStore(this.name);
    for (const entry of await this.store.all()) this.entries.set(entry.key, entry);
    window.addEventListener("online", () => this.flushSoon(0));
    document.addEventListener("visibilitychange", () => {
      if (document.visibilityState === "visible") this.flushSoon(0);
    });
    this.changed();
    return this;
  }

  /** Sequence numbers answered here but not yet acknowledged by the server. */
  pendingSeqs() {
    return new Set([...this.entries.values()].map((e) => e.seq));
  }

  get pending() {
    return this.entries.size;
  }

  changed() {
    this.onChange({ pending: this.entries.size, offline: this.offline, error: this.error });
  }

  /** Persist an answer, then start sending. Resolves once it is safely stored locally. */
  async add(entry) {
    const stored = { ...entry, queuedAt: Date.now() };
    await this.store.put(stored);
    this.entries.set(stored.key, stored);
    this.changed();
    this.flushSoon(0);
  }

  flushSoon(ms) {
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.flush(), ms);
  }

  /** Send every entry in order; one request at a time keeps the server's order check happy. */
  flush() {
    if (!this.flushing) {
      // .finally runs after the assignment, so a flush with nothing to send still clears it.
      this.flushing = this.drain().finally(() => { this.flushing = null; });
    }
    return this.flushing;
  }

  async drain() {
    while (this.entries.size) {
      const next = [...this.entries.values()].sort((a, b) => a.seq - b.seq)[0];
      const outcome = await this.sendOne(next);
      if (outcome === "retry" || typeof outcome === "number") {
        // A server that says when to come back (503 or 429 with Retry-After) is believed,
        // with jitter so that a crowd of browsers does not come back in the same instant.
        const wait = typeof outcome === "number" ? outcome : this.delay;
        this.flushSoon(wait * (0.75 + Math.random() * 0.5));
        this.delay = Math.min(this.delay * 2, RETRY_MAX_MS);
        return;
      }
      this.delay = RETRY_MIN_MS;
    }
  }

  async sendOne(entry) {
    let response;
    try {
      response = await this.send({ ...entry.body, sent_at: new Date().toISOString() });
    } catch (err) {
      this.offline = true;
      this.changed();
      return "retry";
    }
    this.offline = false;
    if (response.status >= 500 || response.status === 429 || response.status === 408) {
      this.changed();
      return retryAfterMs(response) ?? "retry";
    }
    let body = {};
    try { body = await response.json(); } catch (err) { body = {}; }
    if (response.ok) {
      this.error = null;
    } else {
      // A 4xx will not get better by resending: keep a record of it on screen, drop it.
      this.error = body.message || `HTTP ${response.status}`;
    }
    await this.store.remove(entry.key);
    this.entries.delete(entry.key);
    this.changed();
    this.onAck(entry, body, response.status);
    return "done";
  }
}
