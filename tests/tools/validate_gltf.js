// Validate glTF files with the Khronos glTF-Validator; print one JSON report per file.
// Usage: node tests/tools/validate_gltf.js FILE.glb [FILE.glb ...]
// Install: npm install --prefix tests/tools   (reads tests/tools/package.json)
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require(path.join(__dirname, 'node_modules', 'gltf-validator'));

async function main(files) {
  if (files.length === 0) {
    console.error('usage: node validate_gltf.js FILE.glb [FILE.glb ...]');
    process.exit(2);
  }
  const reports = [];
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 200,
      externalResourceFunction: (uri) =>
        Promise.reject(new Error(`external resource ${uri} not expected in a .glb`)),
    });
    reports.push(report);
  }
  process.stdout.write(JSON.stringify(files.length === 1 ? reports[0] : reports, null, 1) + '\n');
}

main(process.argv.slice(2)).catch((err) => {
  console.error(`validation failed to run: ${err && err.message ? err.message : err}`);
  process.exit(1);
});
