#pragma once
// Each binding file registers one function that adds its layer's types to dapcf._core; the
// module runs them in ascending order so types a later file uses are already known.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

namespace dapcf::bindings {

namespace py = pybind11;
using BindFn = void (*)(py::module_&);

struct Registrar {
  Registrar(int order, const char* name, BindFn fn);
};

}  // namespace dapcf::bindings

// Usage: DAPCF_BINDING(20, sim) { py::class_<...>(m, ...); }
#define DAPCF_BINDING(order, name)                                                          \
  static void dapcf_bind_##name(::dapcf::bindings::py::module_& m);                          \
  static const ::dapcf::bindings::Registrar dapcf_registrar_##name(order, #name, &dapcf_bind_##name); \
  static void dapcf_bind_##name(::dapcf::bindings::py::module_& m)
