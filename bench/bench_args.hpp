// bench/: the positional arguments of the benchmark programs, read strictly (a word that is not
// a number, or one out of range, is refused with the usage and exit code 2: atoi read "--help"
// as 0 and started a run that replaced the committed CSV), and -h / --help.
#pragma once
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace granula::bench {

/// -h or --help among the arguments: print the usage and exit 0.
inline void help_exit(int argc, char** argv, const char* usage) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "-h") == 0 || std::strcmp(argv[i], "--help") == 0) {
      std::printf("%s", usage);
      std::exit(0);
    }
}

[[noreturn]] inline void bad_arg(const char* what, const char* word, const char* usage) {
  std::fprintf(stderr, "%s: '%s' is not a valid value\n%s", what, word, usage);
  std::exit(2);
}

/// Argument i as an integer >= lo (def where absent).
inline long long int_arg(int argc, char** argv, int i, long long def, long long lo, const char* what,
                         const char* usage) {
  if (argc <= i) return def;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(argv[i], &end, 10);
  if (errno || end == argv[i] || *end != '\0' || v < lo) bad_arg(what, argv[i], usage);
  return v;
}

/// Argument i as a number > 0 (def where absent).
inline double real_arg(int argc, char** argv, int i, double def, const char* what, const char* usage) {
  if (argc <= i) return def;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(argv[i], &end);
  if (errno || end == argv[i] || *end != '\0' || !(v > 0)) bad_arg(what, argv[i], usage);
  return v;
}

}  // namespace granula::bench
