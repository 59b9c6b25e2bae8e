// node validate_gltf.js MODULE_DIR FILE.glb -> the Khronos glTF validator's JSON report on stdout;
// exit status 1 when the report has errors.
const path = require("path");
const fs = require("fs");
const validator = require(path.resolve(process.argv[2]));
const file = process.argv[3];
const data = new Uint8Array(fs.readFileSync(file));
validator
  .validateBytes(data, { uri: path.basename(file), maxIssues: 1000 })
  .then((report) => {
    process.stdout.write(JSON.stringify(report));
    process.exit(report.issues.numErrors > 0 ? 1 : 0);
  })
  .catch((err) => {
    process.stderr.write(String(err) + "\n");
    process.exit(2);
  });
