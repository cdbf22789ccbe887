// libFuzzer target: the case parser (io::parse_case_string) on arbitrary bytes. A case is
// either accepted or rejected with granula::InputError (exit code 2 of the command line);
// any other exception, a crash or a sanitizer report is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const granula::io::CaseConfig c = granula::io::parse_case_string(text, "<fuzz>");
    (void)c;
  } catch (const granula::InputError&) {
  }
  return 0;
}
