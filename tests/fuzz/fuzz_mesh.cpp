// Mesh files as `posefree render --mesh` and the BOP model reader load them: PLY through
// engine/ply_file.h, OBJ and STL through assimp, glTF and GLB through tinygltf. One target per format (the extension picks the
// loader): FUZZ_MESH_EXTENSION is ".ply", ".obj", ".stl", ".gltf" or ".glb".
#include "engine/mesh.h"
#include "tests/fuzz/fuzz_input.h"

#ifndef FUZZ_MESH_EXTENSION
#error "define FUZZ_MESH_EXTENSION (tests/fuzz/CMakeLists.txt)"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return posefree::fuzz::parse_one([&] {
    const auto path = posefree::fuzz::write_input("input" FUZZ_MESH_EXTENSION, data, size);
    const posefree::Mesh mesh = posefree::load_mesh(path);
    // What every command computes next from a loaded mesh.
    (void)posefree::mesh_bounds(mesh);
    (void)posefree::mesh_diameter(mesh);
  });
}
