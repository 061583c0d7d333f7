// Calls to the app's own API (same origin, under the page's root path), with the contract's
// error shape {"detail": {"error", "message", "where"}} turned into an ApiError.

const rootMeta = document.querySelector('meta[name="lagrangelab-root"]');
export const ROOT = rootMeta ? rootMeta.content.replace(/\/$/, "") : "";

export function url(path) {
  return ROOT + path;
}

export class ApiError extends Error {
  constructor(status, code, message, where) {
    super(message);
    this.status = status;
    this.code = code;
    this.where = where || "";
  }
}

async function errorOf(response) {
  let detail = null;
  try {
    detail = (await response.json()).detail;
  } catch (_) {
    /* not JSON */
  }
  if (detail && typeof detail === "object" && detail.error) {
    return new ApiError(response.status, detail.error, detail.message || "", detail.where);
  }
  const message =
    response.status === 404 ? "This feature is not available on the server (404)." : `The server answered ${response.status}.`;
  return new ApiError(response.status, response.status === 404 ? "not_found" : "server_error", message, "");
}

/** GET (no body) or POST (body; or `method`, e.g. PATCH) JSON; resolves to the parsed answer
 * (`raw`: the Response itself, `accept` its type), rejects with ApiError. */
export async function api(path, body, { signal, raw, method, accept } = {}) {
  const init = { signal, headers: { Accept: accept || (raw ? "*/*" : "application/json") } };
  if (body !== undefined) {
    init.method = method || "POST";
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  return answer(fetch(url(path), init), raw);
}

/** What api() resolves to for the response promise of one fetch. */
async function answer(fetched, raw) {
  let response;
  try {
    response = await fetched;
  } catch (err) {
    if (err && err.name === "AbortError") throw err;
    throw new ApiError(0, "network", "The server cannot be reached; is it still running?", "");
  }
  if (!response.ok) throw await errorOf(response);
  return raw ? response : response.json();
}

/** The promise `cache` keeps under `key`, or `ask()`'s, kept there until it fails (a failure may
 * be retried): each answer fetched once per page. */
function once(cache, key, ask) {
  if (!cache.has(key)) {
    const promise = ask();
    promise.catch(() => cache.delete(key));
    cache.set(key, promise);
  }
  return cache.get(key);
}

const models = new Map();
/** GET /api/models/{id}, once per page and model. */
export function modelInfo(id) {
  return once(models, id, () => api(`/api/models/${encodeURIComponent(id)}`));
}

const derivations = new Map();

// The requests early_derivations.js made as the lesson page's head was read (an empty map when
// it has not run: then it never will post them, and derivation() asks itself).
const early = window.lagrangelabEarlyDerivations || (window.lagrangelabEarlyDerivations = new Map());

/** The response promise of the early request for the model of this key, once (or undefined). */
function takeEarly(key) {
  const response = early.get(key);
  early.delete(key);
  return response;
}

/** The derivation of a model (an id or a model object), fetched once per page (memoised); on a
 *  lesson page, the request early_derivations.js made for it as the page's head was read. */
export function derivation(model) {
  const key = typeof model === "string" ? model : JSON.stringify(model);
  return once(derivations, key, () => {
    const asked = takeEarly(key);
    return asked ? answer(asked) : api("/api/derive", { model });
  });
}

/** The derivation of a model streamed (POST /api/derive?stream=true): `onStep(step)` for each step
 * as soon as the server has it, then resolves to the whole derivation (the "done" event: what
 * derivation() answers, memoised with it); rejects with ApiError (an "error" event carries the
 * contract's error body). A derivation this page already has is replayed at once. `detail`:
 * "full" or "outline" (large expressions deferred: fetch each with derivationPart). */
export async function derivationSteps(model, onStep, { detail = "full" } = {}) {
  const plain = typeof model === "string" ? model : JSON.stringify(model);
  const key = detail === "full" ? plain : `${detail}:${plain}`; // (a full one is derivation()'s too)
  if (derivations.has(key)) {
    const d = await derivations.get(key);
    for (const step of d.steps) onStep(step);
    return d;
  }
  return once(derivations, key, () => streamDerivation(model, onStep, detail));
}

const parts = new Map();

/** One part of a derivation an outline deferred (POST /api/derive/part), fetched once per page. */
export function derivationPart(model, path) {
  const key = `${path}@${typeof model === "string" ? model : JSON.stringify(model)}`;
  return once(parts, key, () => api("/api/derive/part", { model, path }));
}

async function streamDerivation(model, onStep, detail) {
  const body = detail === "full" ? { model } : { model, detail };
  const response = await api("/api/derive?stream=true", body, { raw: true, accept: "text/event-stream" });
  const reader = response.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    buffer += decoder.decode(value, { stream: true });
    let cut;
    while ((cut = buffer.indexOf("\n\n")) >= 0) {
      const event = parseEvent(buffer.slice(0, cut));
      buffer = buffer.slice(cut + 2);
      if (!event) continue; // a comment (the server's heartbeat)
      if (event.name === "step") onStep(event.data);
      else if (event.name === "done") return event.data;
      else if (event.name === "error") {
        const detail = (event.data && event.data.detail) || {};
        throw new ApiError(422, detail.error || "server_error", detail.message || "The derivation failed.", detail.where);
      }
    }
  }
  throw new ApiError(0, "network", "The derivation's stream ended before it was done; try again.", "");
}

/** {name, data} of one server-sent event's text ("event: …" and "data: …" lines), or null. */
function parseEvent(block) {
  let name = "message";
  const data = [];
  for (const line of block.split("\n")) {
    if (line.startsWith("event: ")) name = line.slice(7);
    else if (line.startsWith("data: ")) data.push(line.slice(6));
  }
  return data.length ? { name, data: JSON.parse(data.join("\n")) } : null;
}

/** A human sentence for an error (ApiError or anything thrown). */
export function describe(err) {
  if (err instanceof ApiError) {
    return err.where ? `${err.message} (at ${err.where})` : err.message;
  }
  return String((err && err.message) || err);
}
