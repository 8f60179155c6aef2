// Decodes a LAZ file with laz-perf (npm's WebAssembly build of Hobu's LASzip-compatible
// decoder), for scripts/check-laz.sh: prints one JSON line (points, record length, point
// format, seconds, points per second) and writes the uncompressed records to OUT when given.
// Usage: node laz-perf-decode.mjs NODE_MODULES FILE [OUT]
import { createRequire } from 'module';
import fs from 'fs';
import path from 'path';

const [, , modules, input, output] = process.argv;
const require = createRequire(path.join(path.resolve(modules), 'noop.js'));
const { createLazPerf } = require('laz-perf');
const LazPerf = await createLazPerf();
const file = fs.readFileSync(input);
const data = LazPerf._malloc(file.length);
LazPerf.HEAPU8.set(file, data);
const t0 = process.hrtime.bigint();
const las = new LazPerf.LASZip();
las.open(data, file.length);
const n = las.getCount();
const length = las.getPointLength();
const point = LazPerf._malloc(length);
const all = output ? Buffer.alloc(n * length) : null;
for (let i = 0; i < n; ++i) {
  las.getPoint(point);
  if (all) all.set(LazPerf.HEAPU8.subarray(point, point + length), i * length);
}
const seconds = Number(process.hrtime.bigint() - t0) / 1e9;
console.log(JSON.stringify({ points: n, recordLength: length, format: las.getPointFormat(),
                             seconds, pointsPerSecond: n / seconds }));
if (all) fs.writeFileSync(output, all);
las.delete();
