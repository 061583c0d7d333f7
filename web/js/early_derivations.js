// A lesson page's open derivations, asked for as soon as the page's head is read (a classic
// script, not a module: it runs on its own, before KaTeX and lesson.js's modules are in).
//
// The lesson page names the models of its open (ungated) derive blocks in
// <script type="application/json" id="lesson-derivations"> and loads this script (async) right
// after it, so the requests go out while the page's other scripts load: by the time lesson.js
// runs, a warm server's answers are usually in, and the page is built with them without waiting
// a round trip. It leaves fetch's response promises in window.lagrangelabEarlyDerivations, by
// the key api.js's derivation() memoises them by (an id, or a model object's JSON); api.js takes
// them from there. Had api.js started first (this script came late), it has set that map
// already, and nothing is posted twice.
(() => {
  if (window.lagrangelabEarlyDerivations) return; // api.js ran first: it asks for them itself
  const early = (window.lagrangelabEarlyDerivations = new Map());
  const root = (document.querySelector('meta[name="lagrangelab-root"]')?.content || "").replace(/\/$/, "");
  const list = document.getElementById("lesson-derivations");
  for (const model of list ? JSON.parse(list.textContent) : []) {
    const key = typeof model === "string" ? model : JSON.stringify(model);
    if (early.has(key)) continue;
    const response = fetch(`${root}/api/derive`, {
      method: "POST",
      headers: { Accept: "application/json", "Content-Type": "application/json" },
      body: JSON.stringify({ model }),
      priority: "high",
    });
    response.catch(() => {}); // handled where it is taken (a network error is the taker's to report)
    early.set(key, response);
  }
})();
