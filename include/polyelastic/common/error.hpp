#pragma once
// Typed exceptions of the library. Library code throws these at set-up (reading
// files, validating options); hot loops never throw. Only apps/ turns them into
// exit codes and messages.
#include <cstddef>
#include <stdexcept>
#include <string>

namespace polyelastic {

/// Base of every polyelastic exception.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad user input: a file, a line in it (0 if not applicable) and what is wrong.
/// what() reads "file:line: message" so that it can be printed as is.
class InputError : public Error {
 public:
  InputError(std::string file, std::size_t line, const std::string& message);
  const std::string& file() const noexcept { return file_; }
  std::size_t line() const noexcept { return line_; }

 private:
  std::string file_;
  std::size_t line_;
};

/// An Options struct or argument outside its valid range.
class ConfigError : public Error {
 public:
  using Error::Error;
};

/// An output folder another process is working on (common/folder_lock.hpp):
/// nothing is wrong with the request; it can be made again once that ends.
class FolderBusyError : public Error {
 public:
  using Error::Error;
};

/// A numerical failure that must not be hidden: singular system, NaN, blow-up.
class NumericalError : public Error {
 public:
  using Error::Error;
};

}  // namespace polyelastic
