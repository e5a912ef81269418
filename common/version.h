#pragma once

#include <string>

// The build's versions, stamped on every stored result (provenance). Defined
// in one generated file so that a new commit recompiles one object, not every
// file that includes a header.
namespace granlab {
extern const char* const kVersion;      // project version, e.g. "0.1.0"
extern const char* const kGitDescribe;  // `git describe --always --dirty`, taken at every build (version.cmake)
// What determines the numbers (common/physics_key.cmake): a hash of dem/'s
// sources, the compiler and the library's flags, e.g. "p3f2a9c01d4e5b6a7".
// Results and leases are keyed by it; kGitDescribe is provenance only.
extern const char* const kPhysicsVersion;
extern const char* const kPhysicsFlags;  // the compiler and flags it covers, for `--version`

// What `--version` prints: both versions and what the physics one covers.
inline std::string version_text(const char* program) {
  return std::string(program) + " " + kVersion + "\nbuild   " + kGitDescribe + "\nphysics " + kPhysicsVersion +
         " (dem/ sources and: " + kPhysicsFlags + ")";
}
}  // namespace granlab
