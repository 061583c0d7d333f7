// A lesson page: start the derive requests of its live derivations, wait (briefly) for their
// answers, build each live block, then typeset the math on and near the screen (the rest as it
// comes near: typeset.js).

import { derivation } from "./api.js";
import { buildBlock } from "./blocks.js";
import { countSolved } from "./progress.js";
import { watchScrollables } from "./scrollable.js";
import { typeset, typesetForPrintAndLinks } from "./typeset.js";

const data = JSON.parse(document.getElementById("lesson-data").textContent);
const article = document.querySelector("article.lesson");
const blocks = new Map(data.blocks.map((b) => [b.id, b]));
const placed = [...article.querySelectorAll(".live[data-id]")].map((node) => [node, blocks.get(node.dataset.id)]);

// The derivations are asked for first: api.js's derivation() memoises each model's request, so
// the block built below gets this very promise. A gated block is not
// fetched (it opens only after its exercise is attempted, then fetches itself).
const open = [];
for (const [, block] of placed) {
  if (block && block.kind === "derive" && block.model && !block.gate && !block.error) open.push(derivation(block.model));
}
// A warm server answers a cached derivation in tens of ms, but an answer that arrives after the
// blocks are built is shown only after the page's next frame (its style, layout and paint:
// 100-400 ms on a heavy lesson), a frame later than the text. So the blocks wait for the
// answers, at most WAIT_MS (a cold derivation takes seconds: the page is then built without it,
// and it shows when it comes); the answers in by then are shown in the first frame.
const WAIT_MS = 300;
if (open.length) await Promise.race([Promise.allSettled(open), new Promise((done) => setTimeout(done, WAIT_MS))]);
for (const [node, block] of placed) {
  if (block) buildBlock(node, block, data.slug);
}
typeset(article); // the first screen now, before it is drawn; each derivation typesets its own as it arrives
performance.mark("lagrangelab:typeset"); // tests/browser/test_page_speed.py compares the requests to it
typesetForPrintAndLinks();
watchScrollables(article);

const exercises = data.blocks.filter((b) => b.kind === "exercise").map((b) => b.id);
const meter = document.querySelector(".lesson-meter");
function showProgress() {
  if (!meter) return;
  if (!exercises.length) {
    meter.textContent = "No exercises on this page.";
    return;
  }
  const done = countSolved(data.slug, exercises);
  meter.textContent = `${done} of ${exercises.length} exercise${exercises.length === 1 ? "" : "s"} solved`;
  meter.dataset.complete = String(done === exercises.length);
}
showProgress();
document.addEventListener("lagrangelab:progress", showProgress);
document.documentElement.dataset.ready = "1";
