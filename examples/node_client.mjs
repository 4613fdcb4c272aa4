#!/usr/bin/env node
// Fetch a BRDF table from a running reflectance server as .npy, parse it, and check it
// against the closed form of the Lambertian BRDF, f · cos θi = (albedo/π) · cos θi above the
// horizon and 0 below it. Node 18+ (built-in fetch), no dependencies.
//
// Usage: node examples/node_client.mjs [--url http://127.0.0.1:8080]   (or REFLECTANCE_URL)
// Exits 1 on any mismatch or failed request.

const argUrl = process.argv.indexOf("--url");
const url = (argUrl > 0 ? process.argv[argUrl + 1] : process.env.REFLECTANCE_URL ?? "http://127.0.0.1:8080")
  .replace(/\/+$/, "");

/** Parses a NumPy .npy file (format 1.x-3.x, little-endian f4/f8, C order). */
function parseNpy(buffer) {
  const bytes = new Uint8Array(buffer);
  const magic = String.fromCharCode(...bytes.subarray(1, 6));
  if (bytes[0] !== 0x93 || magic !== "NUMPY") throw new Error("not an .npy file");
  const view = new DataView(buffer);
  const major = bytes[6];
  const headerLength = major === 1 ? view.getUint16(8, true) : view.getUint32(8, true);
  const headerStart = major === 1 ? 10 : 12;
  const header = new TextDecoder("latin1").decode(bytes.subarray(headerStart, headerStart + headerLength));
  const descr = /'descr':\s*'([^']+)'/.exec(header)?.[1];
  const fortran = /'fortran_order':\s*(True|False)/.exec(header)?.[1];
  const shapeText = /'shape':\s*\(([^)]*)\)/.exec(header)?.[1];
  if (!descr || !fortran || shapeText === undefined) throw new Error(`bad .npy header: ${header}`);
  if (fortran !== "False") throw new Error("Fortran order is not supported");
  const shape = shapeText.split(",").map((s) => s.trim()).filter((s) => s).map(Number);
  const offset = headerStart + headerLength;
  const count = shape.reduce((a, b) => a * b, 1);
  const kinds = { "<f4": [Float32Array, 4, "getFloat32"], "<f8": [Float64Array, 8, "getFloat64"] };
  if (!(descr in kinds)) throw new Error(`unsupported dtype ${descr}`);
  const [Typed, size, getter] = kinds[descr];
  const data = new Typed(count);
  for (let i = 0; i < count; i++) data[i] = view[getter](offset + i * size, true);
  return { descr, shape, data, offset };
}

const albedo = [0.2, 0.4, 0.6];
const thetaI = [0.0, 0.5, 1.0, 1.5, 1.8]; // 1.8 rad is below the horizon
const thetaO = [0.3, 1.2];
const phiD = [0.0, 2.5];
const request = {
  model: "lambert",
  params: { albedo },
  directions: { isotropic_grid: { theta_i: { values: thetaI }, theta_o: { values: thetaO }, phi_d: { values: phiD } } },
  cosine_weighted: true,
  dtype: "float64",
};

const response = await fetch(`${url}/v1/evaluate`, {
  method: "POST",
  headers: { "Content-Type": "application/json", Accept: "application/x-npy" },
  body: JSON.stringify(request),
});
if (!response.ok) {
  console.error(`HTTP ${response.status}: ${await response.text()}`);
  process.exit(1);
}
const table = parseNpy(await response.arrayBuffer());
const failures = [];
const expectShape = [thetaI.length, thetaO.length, phiD.length, 3];
if (table.shape.join(",") !== expectShape.join(",")) failures.push(`shape ${table.shape} != ${expectShape}`);
if (response.headers.get("x-shape") !== table.shape.join(",")) failures.push(`X-Shape ${response.headers.get("x-shape")}`);
if (table.descr !== "<f8") failures.push(`dtype ${table.descr}`);
if (table.offset % 64 !== 0) failures.push(`data offset ${table.offset} is not a multiple of 64`);
const timing = response.headers.get("server-timing") ?? "";
if (!/eval;dur=[0-9.]+/.test(timing)) failures.push(`Server-Timing ${timing}`);

// Row-major [θi][θo][φd][channel]; every value against the closed form.
let index = 0;
let maxError = 0;
for (const ti of thetaI) {
  for (const _to of thetaO) {
    for (const _pd of phiD) {
      for (const a of albedo) {
        const want = Math.cos(ti) > 0 ? (a / Math.PI) * Math.cos(ti) : 0;
        const got = table.data[index++];
        const error = Math.abs(got - want);
        maxError = Math.max(maxError, error);
        if (error > 1e-15 * Math.max(1, Math.abs(want))) failures.push(`value ${index - 1}: ${got} != ${want}`);
      }
    }
  }
}

if (failures.length > 0) {
  for (const f of failures) console.error(`FAIL ${f}`);
  process.exit(1);
}
console.log(`node_client: shape [${table.shape}] ${table.descr}, max abs error ${maxError.toExponential(2)}, Server-Timing ${timing}`);
