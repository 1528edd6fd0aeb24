// Decode a meshopt- or Draco-compressed glTF with glTF-Transform's own
// decoders and write it uncompressed: an oracle independent of fk's decoding.
// usage: node decompress_gltf.mjs IN OUT  (modules from NODE_PATH's folder)
import { createRequire } from "node:module";
import path from "node:path";

const modules = process.env.NODE_PATH;
const require = createRequire(path.join(modules, "noop.js"));
const { NodeIO } = require("@gltf-transform/core");
const { ALL_EXTENSIONS } = require("@gltf-transform/extensions");
const { MeshoptDecoder } = require("meshoptimizer");
const draco3d = require("draco3dgltf");

await MeshoptDecoder.ready;
const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({
  "meshopt.decoder": MeshoptDecoder,
  "draco3d.decoder": await draco3d.createDecoderModule(),
});
const [input, output] = process.argv.slice(2);
const doc = await io.read(input);
for (const ext of doc.getRoot().listExtensionsUsed()) {
  if (ext.extensionName === "EXT_meshopt_compression" || ext.extensionName === "KHR_draco_mesh_compression") {
    ext.dispose();
  }
}
await io.write(output, doc);
