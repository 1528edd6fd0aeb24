// Run the Khronos glTF-Validator on each file given; print one JSON report per line.
// Usage: node validate_gltf.js FILE...   (NODE_PATH must reach gltf-validator)
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

async function validate(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const folder = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(folder, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  return { file, numErrors: report.issues.numErrors, numWarnings: report.issues.numWarnings,
           messages: report.issues.messages };
}

(async () => {
  for (const file of process.argv.slice(2)) {
    console.log(JSON.stringify(await validate(file)));
  }
})().catch((err) => { console.error(String(err)); process.exit(2); });
