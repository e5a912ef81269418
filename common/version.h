#pragma once
// The code's version and git description, stamped on every stored result
// (provenance). Defined in one generated file so that a new commit recompiles
// one object, not every file that includes a header.
namespace granlab {
extern const char* const kVersion;      // project version, e.g. "0.1.0"
extern const char* const kGitDescribe;  // `git describe --always --dirty`, taken at every build (version.cmake)
}  // namespace granlab
