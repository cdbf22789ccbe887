// Internal to the io module: parsing of [[clump]] templates (clumps/clumps.hpp).
#pragma once
#include "toml_reader.hpp"

namespace granula::io::detail {

void read_clumps(Reader& top, CaseConfig& c);

}  // namespace granula::io::detail
