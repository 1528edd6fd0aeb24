// Run the Khronos glTF-Validator on each file given; print one JSON report per line.
// Usage: node validate_gltf.js FILE...   (NODE_PATH must reach gltf-validator)
//    or: node validate_gltf.js -         (one JSON-quoted path a line on stdin, a report line for each:
//                                         tests/conftest.py keeps one running, a start costs 0.25 s)
const fs = require("fs");
const path = require("path");
const readline = require("readline");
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

async function serve() {
  for await (const line of readline.createInterface({ input: process.stdin })) {
    const file = JSON.parse(line);
    let answer;
    try {
      answer = await validate(file);
    } catch (err) {
      answer = { file, error: String(err) };          // the caller fails the test with it
    }
    process.stdout.write(JSON.stringify(answer) + "\n");
  }
}

(async () => {
  const files = process.argv.slice(2);
  if (files.length === 1 && files[0] === "-") {
    await serve();
    return;
  }
  for (const file of files) {
    console.log(JSON.stringify(await validate(file)));
  }
})().catch((err) => { console.error(String(err)); process.exit(2); });
