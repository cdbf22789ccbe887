// A short, deterministic run of the case-parser fuzz target in the normal (GCC) test suite:
// every case of cases/ and tests/bad_cases/ (the libFuzzer seed corpus), then a fixed number of
// mutations of each (byte flips, deletions, duplications, truncations, splices of two seeds,
// schema keys and TOML punctuation inserted) from a fixed-seed generator. Every input must be
// accepted or rejected with granula::InputError, as in tests/fuzz/fuzz_case.cpp; any other
// exception fails the test and prints the input. (bench/fuzz.sh runs the real libFuzzer
// target with ASan and UBSan for minutes; scripts/sanitize.sh runs this test under them.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"

namespace {

namespace fs = std::filesystem;

std::vector<std::string> seeds() {
  std::vector<std::string> out;
  for (const char* dir : {"cases", "tests/bad_cases"})
    for (const auto& e : fs::directory_iterator(fs::path(GRANULA_SOURCE_DIR) / dir)) {
      if (e.path().extension() != ".toml") continue;
      std::ifstream in(e.path(), std::ios::binary);
      std::ostringstream s;
      s << in.rdbuf();
      out.push_back(s.str());
    }
  std::sort(out.begin(), out.end());  // directory order is not fixed
  return out;
}

/// "" when the parser accepts the input (accepted = true) or rejects it with InputError,
/// else what escaped.
std::string parse_outcome(const std::string& text, bool& accepted) {
  accepted = false;
  try {
    (void)granula::io::parse_case_string(text, "<fuzz>");
    accepted = true;
  } catch (const granula::InputError&) {
  } catch (const std::exception& e) {
    return std::string("std::exception: ") + e.what();
  } catch (...) {
    return "an exception that is not a std::exception";
  }
  return "";
}

std::string mutate(std::string s, const std::vector<std::string>& all, std::mt19937_64& rng) {
  static const char* tokens[] = {"[[",       "]]",     "[",         "]",          "{",          "}",
                                 "=",        ",",      "\"",        "'''",        "\n",         "#",
                                 "1e308",    "-1",     "0",         "nan",        "inf",        "-inf",
                                 "true",     "\"\"",   "[]",        "{}",         "0x7fffffff", "9223372036854775807",
                                 "1e-320",   "radius", "count",     "region",     "clump",      "dipole",
                                 "members",  "hole",   "motion",    "dimension",  "dt",         "[[particles]]",
                                 "[[wall]]", "[tray]", "[[clump]]", "[[feeder]]", "[[hopper]]"};
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int e = 0; e < edits; ++e) {
    const std::size_t n = s.size();
    const std::size_t at = n ? rng() % (n + 1) : 0;
    switch (rng() % 6) {
      case 0:
        if (n) s[at % n] = static_cast<char>(rng() & 0xff);
        break;
      case 1:
        if (n) s.erase(at % n, 1 + rng() % 16);
        break;
      case 2:
        if (n) s.insert(at, s.substr(at % n, 1 + rng() % 32));
        break;
      case 3:
        s.resize(at);
        break;
      case 4: {
        const std::string& o = all[rng() % all.size()];
        if (!o.empty()) s.insert(at, o.substr(rng() % o.size(), 1 + rng() % 200));
        break;
      }
      default:
        s.insert(at, tokens[rng() % (sizeof tokens / sizeof *tokens)]);
    }
  }
  return s;
}

}  // namespace

TEST(FuzzReplay, SeedCorpusAndMutationsAreAcceptedOrRejectedCleanly) {
  const auto all = seeds();
  ASSERT_GT(all.size(), 40u);
  std::mt19937_64 rng(20261213);
  long long inputs = 0, accepted = 0;
  const int per_seed = 150;
  for (const std::string& s : all) {
    for (int k = 0; k <= per_seed; ++k) {
      const std::string text = k == 0 ? s : mutate(s, all, rng);
      ++inputs;
      bool ok = false;
      const std::string bad = parse_outcome(text, ok);
      if (bad.empty()) {
        accepted += ok ? 1 : 0;
        continue;
      }
      ADD_FAILURE() << bad << "\n--- input (" << text.size() << " bytes) ---\n" << text.substr(0, 4000);
      return;
    }
  }
  std::printf(
      "[ measured ] %lld inputs (%zu seeds + %d mutations each), %lld accepted, the rest rejected with InputError\n",
      inputs, all.size(), per_seed, accepted);
}
