// Helpers shared by the binding files.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <vector>

#include "slflc/axis.hpp"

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

void bind_flight(nb::module_& m);

}  // namespace slflc_bindings
