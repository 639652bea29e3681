// Validate one glTF/GLB file with the Khronos glTF-Validator and print a JSON summary.
//
// Usage: node tools/gltf_validate.mjs FILE
// Prints {"uri", "validatorVersion", "numErrors", "numWarnings", "numInfos", "numHints",
//         "truncated", "messages": [{"code", "severity", "message", "pointer"}]} on stdout.
// Severity: 0 error, 1 warning, 2 info, 3 hint. Exit status 0 when the report was
// produced (whatever it says), 1 when the file could not be read or validated at all.
// Install the validator first: cd tools && npm ci
import fs from "node:fs";
import path from "node:path";
import validator from "gltf-validator";

const file = process.argv[2];
if (!file) {
  console.error("usage: node tools/gltf_validate.mjs FILE");
  process.exit(1);
}

let bytes;
try {
  bytes = new Uint8Array(fs.readFileSync(file));
} catch (err) {
  console.error(`cannot read ${file}: ${err.message}`);
  process.exit(1);
}

const loadExternal = (uri) =>
  new Promise((resolve, reject) => {
    fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
      err ? reject(err.toString()) : resolve(new Uint8Array(data)),
    );
  });

try {
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: loadExternal,
  });
  const issues = report.issues;
  console.log(
    JSON.stringify({
      uri: report.uri,
      validatorVersion: report.validatorVersion,
      numErrors: issues.numErrors,
      numWarnings: issues.numWarnings,
      numInfos: issues.numInfos,
      numHints: issues.numHints,
      truncated: issues.truncated,
      messages: issues.messages.map((m) => ({
        code: m.code,
        severity: m.severity,
        message: m.message,
        pointer: m.pointer ?? null,
      })),
    }),
  );
} catch (err) {
  console.error(`glTF-Validator could not validate ${file}: ${err}`);
  process.exit(1);
}
