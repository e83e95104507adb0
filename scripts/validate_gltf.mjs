// Validate a .glb/.gltf with the Khronos glTF validator and print the report summary as JSON.
//
//   node scripts/validate_gltf.mjs model.glb [--full]
//
// The npm package "gltf-validator" is looked up in $GLTF_VALIDATOR_DIR (a folder holding
// node_modules/), then build/tools/ of this repository, then the ordinary Node resolution.
// Prints {"numErrors", "numWarnings", "numInfos", "numHints", "messages": [...]} (messages of
// severity error and warning only, unless --full); exit code 0 when there are no errors and no
// warnings, 1 when there are, 2 when the validator cannot be found or the file cannot be read.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const repo = resolve(dirname(fileURLToPath(import.meta.url)), "..");
const bases = [process.env.GLTF_VALIDATOR_DIR, join(repo, "build", "tools"), repo].filter(Boolean);

function loadValidator() {
  for (const base of bases) {
    try {
      return createRequire(join(resolve(base), "package.json"))("gltf-validator");
    } catch {
      // next place
    }
  }
  return null;
}

const args = process.argv.slice(2);
const file = args.find((a) => !a.startsWith("--"));
if (!file) {
  console.error("usage: node scripts/validate_gltf.mjs model.glb [--full]");
  process.exit(2);
}
const validator = loadValidator();
if (!validator) {
  console.error(`gltf-validator not found (looked in ${bases.join(", ")}); ` +
    "install it with: npm install --prefix build/tools gltf-validator");
  process.exit(2);
}
let bytes;
try {
  bytes = new Uint8Array(readFileSync(file));
} catch (e) {
  console.error(`cannot read ${file}: ${e.message}`);
  process.exit(2);
}
const report = await validator.validateBytes(bytes, {
  uri: file,
  maxIssues: 200,
  externalResourceFunction: () => Promise.reject(new Error("external resources are not allowed")),
});
const issues = report.issues;
const full = args.includes("--full");
const summary = {
  validatorVersion: report.validatorVersion,
  numErrors: issues.numErrors,
  numWarnings: issues.numWarnings,
  numInfos: issues.numInfos,
  numHints: issues.numHints,
  messages: issues.messages.filter((m) => full || m.severity <= 1),
  info: report.info,
};
console.log(JSON.stringify(summary, null, 1));
process.exit(issues.numErrors + issues.numWarnings > 0 ? 1 : 0);
