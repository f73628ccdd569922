#pragma once
// Binds a params struct from its one description (core/params.hpp): a default constructor,
// one read-write attribute per described field with its meaning as the docstring, validate(),
// and __dapcf_fields__ = ((name, doc), ...) for the YAML schema and docs/parameters.md.
#include <pybind11/pybind11.h>

#include "dapcf/core/params.hpp"

namespace dapcf {

namespace py = pybind11;

template <class T>
struct PybindFieldBinder {
  py::class_<T>& cls;
  py::list fields;
  template <class M>
  void field(const char* name, M T::*member, const char* doc) {
    cls.def_readwrite(name, member, doc);
    fields.append(py::make_tuple(name, doc));
  }
};

template <class T>
py::class_<T> bindParams(py::module_& m, const char* name, const char* doc = "") {
  py::class_<T> cls(m, name, doc);
  cls.def(py::init<>());
  PybindFieldBinder<T> binder{cls, py::list()};
  T::describe(binder);
  cls.def("validate", [](const T& t) { t.validate(); });
  cls.attr("__dapcf_fields__") = py::tuple(binder.fields);
  return cls;
}

}  // namespace dapcf
