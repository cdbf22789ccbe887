// granula::core — the error types. InputError (exit code 2) is bad input: it carries the
// key, the file and the line. RunError (exit code 1) is a failure during a run.
#pragma once
#include <cstdio>
#include <stdexcept>
#include <string>

namespace granula {

class InputError : public std::runtime_error {
 public:
  InputError(std::string file, int line, std::string key, const std::string& what)
      : std::runtime_error(format(file, line, key, what)), file_(std::move(file)), line_(line), key_(std::move(key)) {}
  explicit InputError(const std::string& what) : std::runtime_error(what), line_(0) {}
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& key() const { return key_; }

 private:
  static std::string format(const std::string& file, int line, const std::string& key, const std::string& what) {
    // A command-line option (no file): "option '--until': ...", not a case key.
    if (file.empty() && key.rfind("--", 0) == 0) return "option '" + key + "': " + what;
    std::string s = file.empty() ? std::string("<case>") : file;
    if (line > 0) s += ":" + std::to_string(line);
    s += ": ";
    if (!key.empty()) s += "key '" + key + "': ";
    return s + what;
  }
  std::string file_;
  int line_;
  std::string key_;
};

class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A number for a message: six significant digits, as a stream prints it by default.
inline std::string format_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

}  // namespace granula
