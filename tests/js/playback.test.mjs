// The per-clip playback log's pure parts (media.js): entries, stalls, roles (node --test).
import { test } from "node:test";
import assert from "node:assert/strict";

const { clipFile, newClipEntry, newPlaybackLog, noteStall, noteStallEnd, replayLog, roleOf } =
  await import("../../static/js/media.js");

test("a clip's entry names its media file, not its URL's path or query", () => {
  assert.equal(clipFile("/media/ab12.webm"), "ab12.webm");
  assert.equal(clipFile("https://cdn.example/m/ab12.webm?retry=1#t"), "ab12.webm");
  assert.equal(clipFile(undefined), "");
  assert.deepEqual(newClipEntry({ url: "/media/c1.mp4" }, "context"), {
    file: "c1.mp4", role: "context", play: 1, onset_lag_ms: null, stalls: 0, stalled_ms: 0,
    played_to_end: false, error: null,
  });
});

test("a replay's entries join the trial's clips; the answer's fields stay the first playing's", () => {
  const log = newPlaybackLog();
  log.clips.push(newClipEntry({ url: "/media/t.webm", target: true }, "target"));
  log.onset_lag_ms = 12;
  log.played_to_end = true;
  const replay = replayLog(log);
  const again = newClipEntry({ url: "/media/t.webm", target: true }, "target", 2);
  replay.clips.push(again);
  noteStall(replay, again);
  replay.played_to_end = false; // a replay stopped by the answer
  assert.deepEqual(log.clips.map((c) => [c.role, c.play]), [["target", 1], ["target", 2]]);
  assert.equal(log.stalls, 0);
  assert.equal(log.played_to_end, true);
  assert.equal(log.onset_lag_ms, 12);
});

test("a context clip's stalls count in its entry and in the trial's total", () => {
  const log = newPlaybackLog();
  const context = newClipEntry({ url: "/media/c.webm" }, "context");
  const target = newClipEntry({ url: "/media/t.webm", target: true }, "target");
  log.clips.push(context, target);
  noteStall(log, context);
  noteStallEnd(context, 120.04);
  noteStall(log, context);
  noteStallEnd(context, 30);
  noteStall(log, target);
  assert.equal(context.stalls, 2);
  assert.equal(context.stalled_ms, 150);
  assert.equal(target.stalls, 1);
  assert.equal(log.stalls, 3);
});

test("roles: the target and context by default, a kind's name for the target", () => {
  assert.equal(roleOf({ target: true }), "target");
  assert.equal(roleOf({}), "context");
  assert.equal(roleOf({ target: true }, "b"), "b");
  assert.equal(roleOf({}, "b"), "context");
});
