#!/usr/bin/env node
// Validate a glTF 2.0 file (.glb or .gltf) with the Khronos glTF-Validator (npm package gltf-validator).
//
// Usage: node tools/gltf_validate.js file.glb [--max-issues N]
// Prints the validator's report as JSON on stdout (its "issues" hold numErrors, numWarnings, numInfos,
// numHints and the messages) and a one-line summary on stderr; exits 1 when there are errors, 2 when the
// file cannot be read. Install the package beside this script: cd tools && npm install gltf-validator
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const args = process.argv.slice(2);
const file = args.find((arg) => !arg.startsWith('--'));
const maxIndex = args.indexOf('--max-issues');
const maxIssues = maxIndex >= 0 ? Number(args[maxIndex + 1]) : 100;
if (!file) {
  console.error('usage: node gltf_validate.js file.glb [--max-issues N]');
  process.exit(2);
}

let bytes;
try {
  bytes = new Uint8Array(fs.readFileSync(file));
} catch (error) {
  console.error(`${file}: cannot read: ${error.message}`);
  process.exit(2);
}

// External resources (a .gltf's .bin and images) are read relative to the file; a .glb carries its own.
const externalResourceFunction = (uri) => new Promise((resolve, reject) => {
  fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (error, data) => {
    if (error) reject(error.toString()); else resolve(new Uint8Array(data));
  });
});

validator.validateBytes(bytes, { uri: path.basename(file), maxIssues, externalResourceFunction })
  .then((report) => {
    const issues = report.issues;
    console.log(JSON.stringify(report, null, 1));
    console.error(`${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, `
                  + `${issues.numInfos} infos, ${issues.numHints} hints (gltf-validator ${report.validatorVersion})`);
    process.exit(issues.numErrors ? 1 : 0);
  })
  .catch((error) => {
    console.error(`${file}: validator failed: ${error}`);
    process.exit(2);
  });
