// Helpers shared by the binding files.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <vector>

#include "slflc/axis.hpp"
#include "slflc/sim/parameters.hpp"

#include <nanobind/stl/tuple.h>

#include <tuple>
#include <type_traits>

namespace slflc_bindings {

namespace nb = nanobind;

template <class T>
using Array1 = nb::ndarray<nb::numpy, T, nb::ndim<1>>;

// Hand a vector's memory to numpy without copying.
template <class T>
Array1<T> to_numpy(std::vector<T>&& values) {
    auto* owned = new std::vector<T>(std::move(values));
    nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return Array1<T>(owned->data(), {owned->size()}, owner);
}

inline void raise_if_failed(const slflc::ConfigCheck& check) {
    if (!check.ok) throw nb::value_error(check.message);
}

using Triple = std::tuple<double, double, double>;

inline Triple as_triple(const slflc::sim::Vec3& v) { return {v.x, v.y, v.z}; }
inline slflc::sim::Vec3 as_vec3(const Triple& t) {
    return {std::get<0>(t), std::get<1>(t), std::get<2>(t)};
}

// A parameter struct bound field by field from its declaration (vectors as (x, y, z) tuples).
template <class T>
nb::class_<T> bind_parameters(nb::module_& m, const char* name, const char* doc = nullptr) {
    nb::class_<T> cls(m, name, doc);
    cls.def(nb::init<>());
    slflc::Parameters<T>::each_member([&](const slflc::ParameterInfo& info, auto member) {
        using Value = std::remove_reference_t<decltype(std::declval<T&>().*member)>;
        if constexpr (std::is_same_v<Value, slflc::sim::Vec3>)
            cls.def_prop_rw(
                info.name, [member](const T& p) { return as_triple(p.*member); },
                [member](T& p, const Triple& t) { p.*member = as_vec3(t); }, info.description);
        else
            cls.def_rw(info.name, member, info.description);
    });
    return cls;
}



void bind_flight(nb::module_& m);

}  // namespace slflc_bindings
