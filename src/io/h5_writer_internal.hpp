// Internal to the io module: what the HDF5 frames (h5_writer.cpp) and their XDMF sidecar
// (xdmf.cpp) share.
#pragma once
#include <string>

namespace granula::io::detail {

inline constexpr const char* kH5Name = "granula.h5";

/// The group name of frame i under /frames: "NNNNNN" (six digits, zero-padded).
std::string frame_name(int i);

}  // namespace granula::io::detail
