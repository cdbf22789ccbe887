// Internal to the io module: parsing of [[wall]] (geometry/wall.hpp, geometry/mesh.hpp).
#pragma once
#include "toml_reader.hpp"

namespace granula::io::detail {

/// [[wall]]: planes, lines, segments, rectangles, boxes, floors with holes, meshes (files:
/// load the mesh files; a stored case read back without them keeps its mesh walls empty).
void read_walls(Reader& top, CaseConfig& c, bool files);

}  // namespace granula::io::detail
