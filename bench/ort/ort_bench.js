// ONNX Runtime peer of bench/compare.py: times ONNX models on the CPU execution provider.
//   node ort_bench.js --threads 2 --repeat 10 [--warmup 1] CASE...   CASE = name=model.onnx:input:batch:c,h,w
// Prints one JSON object {name: [ms per run, ...]} (the batch's time, not per phrase).
'use strict';
const ort = require('onnxruntime-node');

async function main() {
  const args = process.argv.slice(2);
  let threads = 2, repeat = 10, warmup = 1;
  const cases = [];
  for (let i = 0; i < args.length; ++i) {
    if (args[i] === '--threads') threads = parseInt(args[++i], 10);
    else if (args[i] === '--repeat') repeat = parseInt(args[++i], 10);
    else if (args[i] === '--warmup') warmup = parseInt(args[++i], 10);
    else cases.push(args[i]);
  }
  const result = {};
  for (const c of cases) {
    const [name, spec] = c.split('=');
    const [path, input, batch, dims] = spec.split(':');
    const shape = [parseInt(batch, 10), ...dims.split(',').map((d) => parseInt(d, 10))];
    const session = await ort.InferenceSession.create(path, {
      executionProviders: ['cpu'], intraOpNumThreads: threads, interOpNumThreads: 1,
      graphOptimizationLevel: 'all', executionMode: 'sequential',
    });
    const count = shape.reduce((a, b) => a * b, 1);
    const data = new Float32Array(count);
    for (let i = 0; i < count; ++i) data[i] = Math.sin(i * 0.001);
    const feeds = {[input]: new ort.Tensor('float32', data, shape)};
    for (let w = 0; w < warmup; ++w) await session.run(feeds);  // warm-up
    const ms = [];
    for (let r = 0; r < repeat; ++r) {
      const t0 = process.hrtime.bigint();
      await session.run(feeds);
      ms.push(Number(process.hrtime.bigint() - t0) / 1e6);
    }
    result[name] = ms;
    await session.release();
  }
  process.stdout.write(JSON.stringify(result) + '\n');
}

main().catch((e) => { process.stderr.write(`ort_bench.js: ${e.message}\n`); process.exit(1); });
