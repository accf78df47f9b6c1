// node validate_gltf.js FILE.glb: runs the Khronos glTF validator on FILE and prints its
// summary; exit 1 when it reports an error (warnings and infos are printed, not fatal).
"use strict";
const fs = require("fs");
const path = require("path");
const validator = require(path.join(__dirname, "node_modules", "gltf-validator"));
const file = process.argv[2];
validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {maxIssues: 100})
  .then((report) => {
    const i = report.issues;
    console.log(`${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
    for (const m of i.messages) console.log(`  ${m.severity === 0 ? "error" : m.severity === 1 ? "warning" : "info"} ${m.code} ${m.pointer || ""}: ${m.message}`);
    process.exit(i.numErrors === 0 ? 0 : 1);
  })
  .catch((e) => { console.error(`${file}: validator failed: ${e}`); process.exit(1); });
