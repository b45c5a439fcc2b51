// What build this is, recorded with every experiment. Defined in a file CMake generates
// at configure time (common/build_info.cpp.in), so that only that one file changes with
// the commit, not the compile flags of every translation unit.
#pragma once

namespace testbed {

extern const char* const kSoftwareVersion;  // the project's version, e.g. "0.1.0"
extern const char* const kGitCommit;        // the commit the build came from, or "unknown"

}  // namespace testbed
