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

/** GET (no body) or POST (body; or `method`, e.g. PATCH) JSON; resolves to the parsed answer,
 * rejects with ApiError. */
export async function api(path, body, { signal, raw, method } = {}) {
  const init = { signal, headers: { Accept: raw ? "*/*" : "application/json" } };
  if (body !== undefined) {
    init.method = method || "POST";
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(url(path), init);
  } catch (err) {
    if (err && err.name === "AbortError") throw err;
    throw new ApiError(0, "network", "The server cannot be reached; is it still running?", "");
  }
  if (!response.ok) throw await errorOf(response);
  return raw ? response : response.json();
}

const derivations = new Map();

/** The derivation of a model (an id or a model object), fetched once per page (memoised). */
export function derivation(model) {
  const key = typeof model === "string" ? model : JSON.stringify(model);
  if (!derivations.has(key)) {
    const promise = api("/api/derive", { model });
    promise.catch(() => derivations.delete(key)); // a failure may be retried
    derivations.set(key, promise);
  }
  return derivations.get(key);
}

/** A human sentence for an error (ApiError or anything thrown). */
export function describe(err) {
  if (err instanceof ApiError) {
    return err.where ? `${err.message} (at ${err.where})` : err.message;
  }
  return String((err && err.message) || err);
}
