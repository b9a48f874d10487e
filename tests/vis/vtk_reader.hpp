#pragma once
// Reads .vtp files back with VTK itself (python3-vtk9, tests/vis/read_vtp.py)
// so that the writer is checked by the library ParaView uses, not by our own
// parser. Tests skip with a message when VTK's Python module is missing.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace polyelastic::test {

// A python3 that can import VTK's XML readers, or "" (Debian's python3-vtk9
// installs into /usr/bin/python3, which may not be the first python3 on PATH).
inline std::string vtk_python() {
  for (const char* py : {"/usr/bin/python3", "python3"}) {
    const std::string cmd = std::string(py) + " -c 'import vtkmodules.vtkIOXML' > /dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return "";
}

inline nlohmann::json read_vtp(const std::string& python, const std::vector<std::string>& files) {
  std::string cmd = python + " '" + std::string(POLYELASTIC_SOURCE_DIR) + "/tests/vis/read_vtp.py'";
  for (const std::string& f : files) cmd += " '" + f + "'";
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {};
  std::string out;
  char buf[65536];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int rc = ::pclose(p);
  if (rc != 0 || out.empty()) return {};
  return nlohmann::json::parse(out);
}

}  // namespace polyelastic::test

#define POLYELASTIC_REQUIRE_VTK(py)                                                                   \
  const std::string py = polyelastic::test::vtk_python();                                             \
  if (py.empty()) GTEST_SKIP() << "VTK's Python module is missing (Debian: apt-get install python3-vtk9): " \
                                  "files not read back"
