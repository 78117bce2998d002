#!/usr/bin/env node
// Run the Khronos glTF-Validator (npm `gltf-validator`) on a .glb / .gltf.
//
//   node web/validate.mjs path/to/file.glb [--json]
//
// Prints a summary plus every message (severity: 0 error, 1 warning,
// 2 info, 3 hint) and exits 1 when the report has errors, 2 on usage or
// I/O problems, 0 otherwise.  MOZ_lightmap is not known to the validator; it
// reports it as UNSUPPORTED_EXTENSION, which is not an error.
import fs from 'node:fs';
import path from 'node:path';
import validator from 'gltf-validator';

const SEVERITY = ['error', 'warning', 'info', 'hint'];

const args = process.argv.slice(2);
const asJson = args.includes('--json');
const file = args.find((a) => !a.startsWith('--'));
if (!file) {
	console.error('usage: node validate.mjs <file.glb|file.gltf> [--json]');
	process.exit(2);
}

let bytes;
try {
	bytes = new Uint8Array(fs.readFileSync(file));
} catch (e) {
	console.error(`cannot read ${file}: ${e.message}`);
	process.exit(2);
}

const report = await validator.validateBytes(bytes, {
	uri: path.basename(file),
	maxIssues: 1000,
	externalResourceFunction: (uri) => fs.promises
		.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)))
		.then((b) => new Uint8Array(b)),
});

if (asJson) {
	console.log(JSON.stringify(report, null, 2));
} else {
	const is = report.issues;
	console.log(`glTF-Validator ${report.validatorVersion} on ${file}`);
	console.log(`  errors ${is.numErrors}, warnings ${is.numWarnings}, infos ${is.numInfos}, hints ${is.numHints}`);
	for (const m of is.messages) {
		console.log(`  [${SEVERITY[m.severity] ?? m.severity}] ${m.code}: ${m.message}${m.pointer ? ` (${m.pointer})` : ''}`);
	}
	const info = report.info || {};
	if (info.extensionsUsed) console.log(`  extensionsUsed: ${info.extensionsUsed.join(', ')}`);
	console.log(`  materials ${info.materialCount}, hasTextures ${info.hasTextures}, maxUVs ${info.maxUVs}, ` +
		`drawCalls ${info.drawCallCount}, vertices ${info.totalVertexCount}, triangles ${info.totalTriangleCount}`);
}
process.exit(report.issues.numErrors > 0 ? 1 : 0);
