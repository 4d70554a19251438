// Standalone preview of a talking-head clip: ?track=URL&audio=URL, or files picked by hand.
// ?render=1 shows the face alone for frame-by-frame capture (synthesis/render.py).
// The page exposes `window.avlabHead` (the head) and `window.avlabPreview` for scripts.
import { checkTrack, createTalkingHead, fetchTrack } from "../js/talking_head.js";

const params = new URLSearchParams(window.location.search);
const face = document.getElementById("face");
const audio = document.getElementById("audio");
const status = document.getElementById("status");
if (params.get("render")) document.body.classList.add("render");

const head = createTalkingHead(face, { ariaLabel: "talking head preview" });
let stopFollowing = null;

// Audio is fetched whole into a blob: clips are small, and a blob seeks on any server, even
// one without HTTP range requests (python -m http.server).
async function audioBlobUrl(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`audio ${url}: HTTP ${response.status}`);
  return URL.createObjectURL(await response.blob());
}

function play(trackData, audioUrl) {
  head.load(trackData);
  if (stopFollowing) stopFollowing();
  if (audioUrl) {
    audio.src = audioUrl;
    stopFollowing = head.follow(audio);
  }
  status.textContent = `Track: ${trackData.emotion}, ${head.duration.toFixed(2)} s at ${trackData.fps} fps`;
}

async function loadFromQuery() {
  const trackUrl = params.get("track");
  if (!trackUrl) return;
  try {
    const audioUrl = params.get("audio");
    play(await fetchTrack(trackUrl), audioUrl ? await audioBlobUrl(audioUrl) : null);
  } catch (error) {
    status.textContent = `Could not load the clip: ${error.message}`;
  }
}

document.getElementById("pick").addEventListener("change", async () => {
  const trackFile = document.getElementById("track-file").files[0];
  const audioFile = document.getElementById("audio-file").files[0];
  if (!trackFile) return;
  try {
    const trackData = checkTrack(JSON.parse(await trackFile.text()));
    play(trackData, audioFile ? URL.createObjectURL(audioFile) : null);
  } catch (error) {
    status.textContent = `Could not read the track: ${error.message}`;
  }
});

window.avlabHead = head;
// `stop()` stops following the audio (the head then shows its listening face).
function stop() {
  if (stopFollowing) stopFollowing();
  stopFollowing = null;
}

window.avlabPreview = { play, stop, ready: loadFromQuery() };
