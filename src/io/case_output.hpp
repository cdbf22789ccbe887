// Internal to the io module: parsing of [output], [checkpoint] and [departures].
#pragma once
#include "toml_reader.hpp"

namespace granula::io::detail {

void read_output(Reader& top, CaseConfig& c);
void read_departures(Reader& top, CaseConfig& c);

}  // namespace granula::io::detail
