// Talking to the Cadence REST API (/v1). Every failure becomes an ApiError
// carrying the RFC 9457 problem fields, so the page can always say what
// went wrong instead of staying silent.

export class ApiError extends Error {
  constructor(problem) {
    super(problemText(problem));
    this.problem = problem;
    this.status = problem.status;
  }
}

// One line a person can read: "Invalid BVH (422): line 7, column 3: ...".
export function problemText(problem) {
  const title = problem.title || "Request failed";
  const status = problem.status ? ` (${problem.status})` : "";
  let detail = problem.detail || "";
  if (Array.isArray(detail)) detail = detail.map((d) => d.msg || JSON.stringify(d)).join("; ");
  else if (typeof detail === "object") detail = JSON.stringify(detail);
  const where = [];
  if (problem.line != null && !String(detail).includes(`line ${problem.line}`)) {
    where.push(`line ${problem.line}`);
    if (problem.column != null) where.push(`column ${problem.column}`);
  }
  const loc = where.length ? ` [${where.join(", ")}]` : "";
  return `${title}${status}${detail ? ": " + detail : ""}${loc}`;
}

async function readProblem(response) {
  let body = null;
  const text = await response.text().catch(() => "");
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (body && typeof body === "object" && !Array.isArray(body)) {
    return { status: response.status, ...body };
  }
  return {
    status: response.status,
    title: response.statusText || "HTTP error",
    detail: text ? text.slice(0, 300) : `the server answered ${response.status} with no body`,
  };
}

async function request(path, { method = "GET", body, headers = {}, accept = "application/json" } = {}) {
  const init = { method, headers: { Accept: accept, ...headers } };
  if (body instanceof FormData) {
    init.body = body;
  } else if (body !== undefined) {
    init.body = JSON.stringify(body);
    init.headers["Content-Type"] = "application/json";
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new ApiError({ title: "Network error", detail: `${method} ${path}: ${err.message}` });
  }
  if (!response.ok) throw new ApiError(await readProblem(response));
  return response;
}

async function json(path, options) {
  const response = await request(path, options);
  if (response.status === 204) return null;
  return response.json();
}

// The open retime factor range this server takes ([min, max]), from its own
// contract (/openapi.json states CADENCE_MIN_FACTOR/CADENCE_MAX_FACTOR: the
// maximum on `factor`, the open minimum in the `else` of `if loop`, as a loop
// may be shorter); null if it says none.
export async function factorRange() {
  const doc = await json("/openapi.json");
  const params = doc?.components?.schemas?.RetimeParams || {};
  const factor = params.properties?.factor || {};
  const number = [factor, ...(factor.anyOf || [])].find((s) => s.maximum != null);
  const openMinimum = params.else?.properties?.factor?.minimum ?? number?.minimum;
  return number && openMinimum != null ? [openMinimum, number.maximum] : null;
}

export function uploadMotion(file) {
  const form = new FormData();
  form.append("file", file, file.name);
  return json("/v1/motions", { method: "POST", body: form });
}

export function listMotions({ limit = 100, offset = 0 } = {}) {
  return json(`/v1/motions?limit=${limit}&offset=${offset}`);
}

export function getMotion(id) {
  return json(`/v1/motions/${encodeURIComponent(id)}`);
}

export function analyse(operation, params) {
  return json(`/v1/${operation}`, { method: "POST", body: params });
}

export async function getText(path, accept) {
  const response = await request(path, { accept });
  return response.text();
}

// Run an operation through the job API: POST with Prefer: respond-async,
// then follow the job (held requests: Prefer: wait) until it finishes,
// reporting progress (0..1) on the way.
// A server that answers synchronously (200) is accepted too.
export async function runJob(operation, params, options = {}) {
  const response = await request(`/v1/${operation}`, {
    method: "POST",
    body: params,
    headers: { Prefer: "respond-async" },
  });
  return followJob(response, operation, options);
}

// Submit any job through POST /v1/jobs (a "batch" among them) and follow it
// like runJob.
export async function submitJob(operation, params, options = {}) {
  const response = await request("/v1/jobs", { method: "POST", body: { operation, params } });
  return followJob(response, operation, options);
}

// How long one GET /v1/jobs/{id} may be held (Prefer: wait, RFC 7240): the
// server answers as soon as the job ends, else after this, with its progress.
export const JOB_WAIT_S = 1;

// The job's next state: held by the server (Prefer: wait) until it ends or
// JOB_WAIT_S pass; a server that did not hold it (no Preference-Applied) is
// polled every intervalMs instead.
async function nextJobState(location, intervalMs) {
  const started = performance.now();
  const response = await request(location, { headers: { Prefer: `wait=${JOB_WAIT_S}` } });
  const job = await response.json();
  if (!response.headers.get("Preference-Applied")) {
    const left = intervalMs - (performance.now() - started);
    if (left > 0) await new Promise((resolve) => setTimeout(resolve, left));
  }
  return job;
}

async function followJob(response, operation, { onProgress = () => {}, intervalMs = 150, signal } = {}) {
  if (response.status !== 202) {
    onProgress(1, "succeeded");
    return { job: null, result: await response.json() };
  }
  let job = await response.json().catch(() => ({}));
  const location = response.headers.get("Location") || (job.job_id || job.id ? `/v1/jobs/${job.job_id || job.id}` : null);
  if (!location) throw new ApiError({ title: "Job without a Location", detail: "the server answered 202 without a Location header" });
  const terminal = new Set(["succeeded", "failed", "cancelled", "interrupted"]);
  onProgress(job.progress || 0, job.status || "queued");
  while (!terminal.has(job.status)) {
    if (signal && signal.aborted) throw new ApiError({ title: "Cancelled", detail: "the job was abandoned" });
    job = await nextJobState(location, intervalMs);
    onProgress(job.progress || 0, job.status);
  }
  if (job.status !== "succeeded") {
    const err = job.error || {};
    const problem = typeof err === "object" ? { ...err } : { detail: String(err) };
    problem.title = problem.title || `Job ${job.status}`;
    problem.detail = problem.detail || `the ${operation} job ended as ${job.status}`;
    throw new ApiError(problem);
  }
  const resultUrl = (job.links && job.links.result) || `${location.replace(/\/$/, "")}/result`;
  return { job: { ...job, location, resultUrl }, result: await json(resultUrl) };
}
