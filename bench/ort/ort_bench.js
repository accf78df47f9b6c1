// ONNX Runtime peer of bench/compare.py: times ONNX models on the CPU execution provider, on
// request, with the protocol of m2d-bench --serve (bench/bench_serve.h), so that the driver can
// interleave both run by run.
//   node ort_bench.js --threads 2 CASE...   CASE = name=model.onnx:input:batch:c,h,w
// Writes {"ready": [names]} once every case's session is created, then answers each stdin line
// "NAME REPEAT WARMUP" with {"name": NAME, "samples_ms": [ms per phrase, ...]} (the batch's time
// / batch) or {"error": "..."}; exits at the end of input.
'use strict';
const ort = require('onnxruntime-node');
const readline = require('readline');

async function main() {
  const args = process.argv.slice(2);
  let threads = 2;
  const specs = [];
  for (let i = 0; i < args.length; ++i) {
    if (args[i] === '--threads') threads = parseInt(args[++i], 10);
    else specs.push(args[i]);
  }
  const cases = new Map();
  for (const c of specs) {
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
    cases.set(name, {session, batch: shape[0], feeds: {[input]: new ort.Tensor('float32', data, shape)}});
  }
  const reply = (o) => process.stdout.write(JSON.stringify(o) + '\n');
  reply({ready: [...cases.keys()]});
  const lines = readline.createInterface({input: process.stdin, terminal: false});
  for await (const line of lines) {
    if (line.trim() === '') continue;
    const [name, repeatText, warmupText, extra] = line.trim().split(/\s+/);
    const repeat = Number(repeatText), warmup = Number(warmupText);
    const c = cases.get(name);
    if (!c || extra !== undefined || !Number.isInteger(repeat) || repeat < 1 || !Number.isInteger(warmup) || warmup < 0) {
      reply({error: c ? `expected 'NAME REPEAT WARMUP', got '${line}'` : `no case '${name}'`});
      continue;
    }
    for (let w = 0; w < warmup; ++w) await c.session.run(c.feeds);
    const ms = [];
    for (let r = 0; r < repeat; ++r) {
      const t0 = process.hrtime.bigint();
      await c.session.run(c.feeds);
      ms.push(Number(process.hrtime.bigint() - t0) / 1e6 / c.batch);
    }
    reply({name, samples_ms: ms});
  }
  for (const c of cases.values()) await c.session.release();
}

main().catch((e) => { process.stderr.write(`ort_bench.js: ${e.message}\n`); process.exit(1); });
