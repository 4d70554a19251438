// The outbox resends on 503 after the server's Retry-After, and drops an entry only on 2xx.
import { test } from "node:test";
import assert from "node:assert/strict";

globalThis.window = { addEventListener() {} };
globalThis.document = { addEventListener() {}, visibilityState: "visible" };
const { Outbox, retryAfterMs } = await import("../../static/js/outbox.js");

function reply(status, headers = {}) {
  return {
    status,
    ok: status >= 200 && status < 300,
    headers: { get: (name) => headers[name] ?? null },
    json: async () => ({ stored: status < 300 }),
  };
}

test("Retry-After is read as seconds or a date and kept within bounds", () => {
  assert.equal(retryAfterMs(reply(503, { "Retry-After": "5" })), 5000);
  assert.equal(retryAfterMs(reply(503, { "Retry-After": "0" })), 500);
  assert.equal(retryAfterMs(reply(503, {})), null);
  const soon = new Date(Date.now() + 3000).toUTCString();
  assert.ok(Math.abs(retryAfterMs(reply(503, { "Retry-After": soon })) - 3000) < 1500);
});

test("a 503 is resent after Retry-After and the entry kept until acknowledged", async () => {
  const sent = [];
  const answers = [reply(503, { "Retry-After": "1" }), reply(201)];
  const acked = [];
  const box = new Outbox({
    name: "t",
    send: async (body) => { sent.push({ at: Date.now(), body }); return answers.shift(); },
    onAck: (entry, body, status) => acked.push(status),
  });
  await box.open();
  await box.add({ key: "k1", seq: 0, body: { seq: 0 } });
  await new Promise((r) => setTimeout(r, 50));
  assert.equal(sent.length, 1);
  assert.equal(box.pending, 1);
  await new Promise((r) => setTimeout(r, 1400));
  assert.equal(sent.length, 2);
  assert.ok(sent[1].at - sent[0].at >= 700, "waited about the Retry-After");
  assert.equal(box.pending, 0);
  assert.deepEqual(acked, [201]);
});
