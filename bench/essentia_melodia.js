// Essentia's PredominantPitchMelodia with its defaults (essentia.js, WebAssembly) on a raw
// float32 mono file: the baseline of bench/phrase_metrics.py.
// usage: node essentia_melodia.js SAMPLES.f32 SAMPLE_RATE  -> JSON {hop_seconds, ms, pitch}
const fs = require('fs');
const path = require('path');
const { Essentia, EssentiaWASM } = require(path.join(__dirname, 'node_modules', 'essentia.js'));

const essentia = new Essentia(EssentiaWASM);
const file = process.argv[2];
const sampleRate = parseFloat(process.argv[3]);
const buf = fs.readFileSync(file);
const y = new Float32Array(buf.buffer, buf.byteOffset, buf.length / 4);
const t0 = Date.now();
const u = undefined;  // every parameter at its default except the input's sample rate
const out = essentia.PredominantPitchMelodia(essentia.arrayToVector(y), u, u, u, u, u, u, u, u, u, u, u, u, u, u, u, u,
                                             sampleRate);
const pitch = essentia.vectorToArray(out.pitch);
// Essentia's default hopSize is 128 samples; frame i is centred at i * hop.
console.log(JSON.stringify({ hop_seconds: 128 / sampleRate, ms: Date.now() - t0, pitch: Array.from(pitch) }));
