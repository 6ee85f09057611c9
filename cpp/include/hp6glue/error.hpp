// Typed exceptions of the C++ core. The Python bindings translate each into the matching class of
// hp6glue.errors; C++ code never prints and returns a default instead of throwing.
#pragma once

#include <stdexcept>
#include <string>

namespace hp6glue {

/// Base of every hp6glue error that is not a plain bad argument.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A bad argument: wrong shape, NaN/inf, a matrix that is not a rotation. Python: ValueError.
class InvalidArgument : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Bad input read from a file (URDF, mesh, ...): the message names the file. Python: hp6glue.InputError.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A pose or path the robot cannot reach. Python: hp6glue.UnreachableError.
class UnreachableError : public Error {
 public:
  using Error::Error;
};

}  // namespace hp6glue
