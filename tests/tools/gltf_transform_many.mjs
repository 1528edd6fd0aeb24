// Run several glTF-Transform CLI commands in one node process: the CLI's own
// program (its commands, argument parsing and defaults), each command line
// run in turn as bin/cli.js would run it alone. A start of the CLI costs
// ~0.9 s (its modules); the work of a command on a sample far less.
// usage: node gltf_transform_many.mjs JSON   (a list of argument lists; modules from NODE_PATH's folder)
import path from "node:path";
import { pathToFileURL } from "node:url";

const modules = process.env.NODE_PATH;
const module = (...parts) => pathToFileURL(path.join(modules, ...parts)).href;
const cli = path.join(modules, "@gltf-transform", "cli", "bin", "cli.js");
const { program, programReady } = await import(module("@gltf-transform", "cli", "dist", "cli.mjs"));
// the Caporal program the CLI registers its commands on (its own wrapper's run() takes no arguments)
const { program: caporal } = await import(module("@donmccurdy", "caporal", "dist", "caporal.modern.js"));
if (!caporal.getCommands().some((command) => command.name === "draco")) {
  throw new Error("not the Caporal program glTF-Transform's CLI registered its commands on");
}
program.disableGlobalOption("--silent");       // as bin/cli.js does
await programReady;
for (const argv of JSON.parse(process.argv[2])) {
  process.argv = [process.argv[0], cli, ...argv];
  await caporal.run(argv);
}
