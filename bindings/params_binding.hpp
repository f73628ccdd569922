#pragma once
// Binds a params struct from its one description (core/params.hpp): a default constructor,
// one read-write attribute per described field with its meaning as the docstring, validate(),
// and __dapcf_fields__ = ((name, doc), ...) for the YAML schema and docs/parameters.md.
// __dapcf_int_ranges__ = {name: (min, max)} gives the C++ range of each integer field (and of the
// elements of an integer vector), so Python refuses a value that would not fit before pybind11
// sees it (dapcf.config; pybind11 itself raises a TypeError on overflow).
#include <pybind11/pybind11.h>

#include <limits>
#include <type_traits>
#include <vector>

#include "dapcf/core/params.hpp"

namespace dapcf {

namespace py = pybind11;

template <class M>
struct IntegerElement {
  using type = M;
};
template <class E, class A>
struct IntegerElement<std::vector<E, A>> {
  using type = E;
};

template <class T>
struct PybindFieldBinder {
  py::class_<T>& cls;
  py::list fields;
  py::dict int_ranges;
  template <class M>
  void field(const char* name, M T::*member, const char* doc) {
    cls.def_readwrite(name, member, doc);
    fields.append(py::make_tuple(name, doc));
    using E = typename IntegerElement<M>::type;
    if constexpr (std::is_integral_v<E> && !std::is_same_v<E, bool>)
      int_ranges[name] = py::make_tuple(py::int_(std::numeric_limits<E>::min()), py::int_(std::numeric_limits<E>::max()));
  }
};

template <class T>
py::class_<T> bindParams(py::module_& m, const char* name, const char* doc = "") {
  py::class_<T> cls(m, name, doc);
  cls.def(py::init<>());
  PybindFieldBinder<T> binder{cls, py::list(), py::dict()};
  T::describe(binder);
  cls.def("validate", [](const T& t) { t.validate(); });
  cls.attr("__dapcf_fields__") = py::tuple(binder.fields);
  cls.attr("__dapcf_int_ranges__") = binder.int_ranges;
  return cls;
}

}  // namespace dapcf
