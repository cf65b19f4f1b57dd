#!/usr/bin/env node
// Validate ONE glTF/GLB file with the Khronos glTF-Validator npm package and
// print the JSON report on stdout.
//
//   node tests/khronos_validate.cjs path/to/asset.glb
//
// The package folder is taken from $ANIMTOOL_GLTF_VALIDATOR (if set, only
// there), else /opt/peers/node_modules/gltf-validator, else
// <repo>/.ci/cache/node/node_modules/gltf-validator.
//
// External resources (buffers, images) are read only from the asset's own
// folder or below it: absolute paths, '..' escapes and any 'scheme:' URI are
// refused, which the validator reports as an IO error. data: URIs never reach
// the loader; the validator decodes them itself.
//
// Exit codes: 0 = a report was printed (it may contain errors),
//             2 = the file could not be read or validated,
//             3 = the validator package could not be found / loaded.
"use strict";

const fs = require("fs");
const path = require("path");

const REPO_ROOT = path.resolve(__dirname, "..");

// When $ANIMTOOL_GLTF_VALIDATOR is set it is the only place looked at, so a
// wrong setting fails loudly instead of silently using another copy.
function candidateDirs() {
    const fromEnv = process.env.ANIMTOOL_GLTF_VALIDATOR;
    if (fromEnv) return [path.resolve(fromEnv)];
    return [
        "/opt/peers/node_modules/gltf-validator",
        path.join(REPO_ROOT, ".ci", "cache", "node", "node_modules", "gltf-validator"),
    ];
}

function loadValidator() {
    const tried = [];
    for (const dir of candidateDirs()) {
        if (!fs.existsSync(path.join(dir, "package.json"))) {
            tried.push(dir);
            continue;
        }
        return { validator: require(dir), dir };
    }
    throw new Error("gltf-validator package not found; tried: " + tried.join(", "));
}

// Resolve a URI from the asset into a path inside baseDir, or throw.
function resolveInside(baseDir, uri) {
    if (typeof uri !== "string" || uri.length === 0) {
        throw new Error("empty URI");
    }
    // Any scheme (http:, https:, file:, data:, C: ...) is refused here.
    if (/^[A-Za-z][A-Za-z0-9+.\-]*:/.test(uri)) {
        throw new Error("refusing URI with a scheme: " + uri);
    }
    let decoded;
    try {
        decoded = decodeURIComponent(uri);
    } catch (e) {
        throw new Error("malformed URI: " + uri);
    }
    if (decoded.includes("\0")) {
        throw new Error("refusing URI with a NUL byte");
    }
    if (decoded.startsWith("/") || decoded.startsWith("\\") || path.isAbsolute(decoded)) {
        throw new Error("refusing absolute path: " + uri);
    }
    const segments = decoded.split(/[\\/]+/);
    if (segments.includes("..")) {
        throw new Error("refusing path that leaves the asset folder: " + uri);
    }
    const resolved = path.resolve(baseDir, decoded);
    const rel = path.relative(baseDir, resolved);
    if (rel === "" || rel.startsWith("..") || path.isAbsolute(rel)) {
        throw new Error("refusing path outside the asset folder: " + uri);
    }
    // Symlinks must not lead out either.
    const real = fs.realpathSync(resolved);
    const realRel = path.relative(fs.realpathSync(baseDir), real);
    if (realRel === "" || realRel.startsWith("..") || path.isAbsolute(realRel)) {
        throw new Error("refusing link that leaves the asset folder: " + uri);
    }
    return real;
}

async function main(argv) {
    if (argv.length !== 1) {
        process.stderr.write("usage: node khronos_validate.cjs FILE.gltf|FILE.glb\n");
        return 2;
    }
    const file = path.resolve(argv[0]);

    let loaded;
    try {
        loaded = loadValidator();
    } catch (e) {
        process.stderr.write(String(e && e.message ? e.message : e) + "\n");
        return 3;
    }

    let bytes;
    try {
        bytes = new Uint8Array(fs.readFileSync(file));
    } catch (e) {
        process.stderr.write("cannot read " + file + ": " + e.message + "\n");
        return 2;
    }

    const baseDir = path.dirname(file);
    const externalResourceFunction = (uri) =>
        new Promise((resolve, reject) => {
            let target;
            try {
                target = resolveInside(baseDir, uri);
            } catch (e) {
                reject(e.message);
                return;
            }
            fs.readFile(target, (err, data) => {
                if (err) reject(err.toString());
                else resolve(new Uint8Array(data));
            });
        });

    let report;
    try {
        report = await loaded.validator.validateBytes(bytes, {
            uri: path.basename(file),
            maxIssues: 0,
            writeTimestamp: false,
            externalResourceFunction,
        });
    } catch (e) {
        process.stderr.write("validation failed for " + file + ": " + String(e) + "\n");
        return 2;
    }
    process.stdout.write(JSON.stringify(report) + "\n");
    return 0;
}

main(process.argv.slice(2)).then(
    (code) => {
        process.exitCode = code;
    },
    (e) => {
        process.stderr.write("unexpected failure: " + String(e && e.stack ? e.stack : e) + "\n");
        process.exitCode = 2;
    },
);
