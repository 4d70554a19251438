// Node's built-in test runner (node --test), with the few browser globals the modules use.
import { test } from "node:test";
import assert from "node:assert/strict";

const store = new Map();
globalThis.localStorage = {
  getItem: (k) => (store.has(k) ? store.get(k) : null),
  setItem: (k, v) => store.set(k, String(v)),
  removeItem: (k) => store.delete(k),
};

const { EventLog, TrialMarks, newKey } = await import("../../static/js/interruptions.js");

test("a trial reloaded after its target played reports two exposures, interrupted", () => {
  store.clear();
  const before = new TrialMarks("tok");
  before.begin(7);
  before.exposure(7);
  // The page reloads: a new page finds the mark of the first unanswered trial.
  const after = new TrialMarks("tok");
  const mark = after.resumeAt(7);
  assert.deepEqual(mark, { seq: 7, exposures: 1, interrupted: true });
  after.begin(7); // shown again: the mark is kept
  after.exposure(7);
  assert.deepEqual(after.take(7), { exposures: 2, interrupted: true });
  assert.equal(store.size, 0);
});

test("a clean trial reports one exposure; replays count; other trials' marks are stale", () => {
  store.clear();
  const marks = new TrialMarks("tok");
  marks.begin(3);
  marks.exposure(3);
  marks.exposure(3); // a replay
  marks.exposure(4); // not this trial's
  assert.deepEqual(marks.take(3), { exposures: 2, interrupted: false });
  marks.begin(5);
  assert.equal(marks.resumeAt(6), null, "a mark of another trial is dropped");
  assert.deepEqual(marks.take(6), { exposures: 0, interrupted: false });
});

test("events are queued with a key, their time and an order that follows when they happen", async () => {
  const added = [];
  const log = new EventLog({ add: async (entry) => { added.push(entry); } }, () => 12);
  await log.report("reload");
  await log.report("partial_play", { exposures: 1 });
  await log.report("offline", {}, null);
  assert.deepEqual(added.map((e) => e.body.kind), ["reload", "partial_play", "offline"]);
  assert.deepEqual(added.map((e) => e.body.seq), [12, 12, null]);
  assert.ok(added[0].seq < added[1].seq && added[1].seq < added[2].seq);
  for (const e of added) {
    assert.match(e.body.key, /^[A-Za-z0-9]{16,64}$/);
    assert.equal(e.key, e.body.key);
    assert.ok(!Number.isNaN(Date.parse(e.body.at)));
  }
  assert.notEqual(newKey(), newKey());
});

test("the page's interruptions are reported as they happen", async () => {
  const handlers = {};
  const on = (target) => (type, fn) => { handlers[`${target}:${type}`] = fn; };
  const pushed = [];
  globalThis.document = { visibilityState: "visible", addEventListener: on("document") };
  globalThis.window = { addEventListener: on("window") };
  globalThis.history = { pushState: (state) => pushed.push(state) };
  const reported = [];
  const { watchPage } = await import("../../static/js/interruptions.js");
  watchPage({ report: (kind, detail = {}) => reported.push([kind, detail]) });
  assert.equal(pushed.length, 1, "an entry for Back to come back to");
  document.visibilityState = "hidden";
  handlers["document:visibilitychange"]();
  document.visibilityState = "visible";
  handlers["document:visibilitychange"]();
  handlers["window:offline"]();
  handlers["window:online"]();
  handlers["window:popstate"]();
  handlers["window:pageshow"]({ persisted: false });
  handlers["window:pageshow"]({ persisted: true });
  assert.deepEqual(reported, [
    ["visibility", { state: "hidden" }],
    ["visibility", { state: "visible" }],
    ["offline", {}],
    ["online", {}],
    ["back", { stayed: true }],
    ["back", { from: "cache" }],
  ]);
  assert.equal(pushed.length, 2, "Back keeps the participant on the page");
});
