// dapcf._core: the pybind11 module. Binding files register themselves (registry.hpp); this
// file only runs them in order and maps C++ exceptions to Python ones.
#include <algorithm>
#include <string>
#include <tuple>
#include <vector>

#include "dapcf/core/error.hpp"
#include "registry.hpp"

namespace dapcf::bindings {
namespace {
std::vector<std::tuple<int, std::string, BindFn>>& registry() {
  static std::vector<std::tuple<int, std::string, BindFn>> r;
  return r;
}
}  // namespace

Registrar::Registrar(int order, const char* name, BindFn fn) { registry().emplace_back(order, name, fn); }

}  // namespace dapcf::bindings

PYBIND11_MODULE(_core, m) {
  namespace py = pybind11;
  m.doc() = "DAPCF C++ core: model, simulator, observers, MDNMPC, planner and runtime";
  static py::exception<dapcf::ConfigError> config_error(m, "ConfigError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const dapcf::ConfigError& e) {
      PyErr_SetString(config_error.ptr(), e.what());
    }
  });
  auto& reg = dapcf::bindings::registry();
  std::stable_sort(reg.begin(), reg.end(),
                   [](const auto& a, const auto& b) { return std::get<0>(a) < std::get<0>(b); });
  for (auto& [order, name, fn] : reg) {
    (void)order;
    (void)name;
    fn(m);
  }
  // How this core was built (the flight log's provenance): compiler, build type, flags.
  py::dict build;
  build["compiler"] = std::string(__VERSION__);
  build["build_type"] = std::string(DAPCF_BUILD_TYPE);
  build["cxx_flags"] = std::string(DAPCF_CXX_FLAGS);
  build["native_arch"] = std::string(DAPCF_NATIVE_ARCH_STR);
  m.attr("build_info") = build;
}
