// Internal to the io module: parsing of [tray], [[hopper]] and [[feeder]].
#pragma once
#include "toml_reader.hpp"

namespace granula::io::detail {

void read_setup_sections(Reader& top, CaseConfig& c);

}  // namespace granula::io::detail
