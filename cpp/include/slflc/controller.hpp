// One axis controller of any of the laws, held by value (no heap), for code that chooses
// the law at run time (simulations, the flight runtime).
#pragma once

#include <cstddef>
#include <utility>
#include <variant>

#include "slflc/dob_flc_axis.hpp"
#include "slflc/flc_axis.hpp"
#include "slflc/flc_i_axis.hpp"
#include "slflc/indi_axis.hpp"
#include "slflc/l1_axis.hpp"
#include "slflc/pid_equivalent_axis.hpp"
#include "slflc/slflc_axis.hpp"

namespace slflc {

// The law registry: every law's axis class, once, in one list. What is per law is derived from
// it: the parameter variant (each axis' params_type), the axis variant, each law's name (its
// LawName), the index Python and scenarios address a law by, and the bindings' table. Adding a
// law: its header (an AxisBase law with `law` and `params_type`), this list, the scenario's
// settings table (slflc/sim/controller_settings.hpp) and its tests.
template <class... Axes>
struct LawRegistry {
    using Law = std::variant<Axes...>;
    using Params = std::variant<typename Axes::params_type...>;
    static constexpr std::size_t size = sizeof...(Axes);
    static constexpr LawName names[size] = {Axes::law...};
};
using Laws = LawRegistry<FlcAxis, FlcIAxis, SlflcAxis, DobFlcAxis, PidEquivalentAxis, L1Axis,
                         IndiAxis>;
using AxisParams = Laws::Params;
inline constexpr const LawName (&law_names)[Laws::size] = Laws::names;

// A law as a type, to dispatch on: LawTag<SlflcAxis>{}.
template <class Axis>
struct LawTag {
    using axis = Axis;
};

namespace detail {
template <class R, class F, std::size_t... I>
R with_law(std::size_t index, F& f, std::index_sequence<I...>) noexcept {
    R result{};
    ((index == I ? (void)(result = f(LawTag<std::variant_alternative_t<I, Laws::Law>>{})) : void()),
     ...);
    return result;
}
}  // namespace detail

// f(LawTag<Axis>{}) for the registry's law at `index`; a default R for an index out of range.
template <class F>
auto with_law(std::size_t index, F f) noexcept {
    using R = decltype(f(LawTag<FlcAxis>{}));
    return detail::with_law<R>(index, f, std::make_index_sequence<Laws::size>{});
}

// The registry's index of the law named `key`, or -1.
inline int law_index(const char* key) noexcept {
    for (std::size_t i = 0; i < Laws::size; ++i) {
        const char *a = law_names[i].key, *b = key;
        while (*a && *a == *b) ++a, ++b;
        if (*a == *b) return static_cast<int>(i);
    }
    return -1;
}

class AxisController {
public:
    // On failure the controller keeps its previous law and parameters.
    ConfigCheck configure(const AxisParams& params) noexcept {
        ConfigCheck c = with_law(params.index(), [&](auto tag) {
            using Axis = typename decltype(tag)::axis;
            return configure_as<Axis>(*std::get_if<typename Axis::params_type>(&params));
        });
        if (c) configured_ = true;
        return c;
    }

    // Before a successful configure() every step is refused (status not_configured, command 0).
    AxisOutput step(const AxisMeasurement& m, const AxisReference& r, double dt) noexcept {
        if (!configured_) {
            AxisOutput out;
            out.status = StepStatus::not_configured;
            return out;
        }
        return std::visit([&](auto& axis) { return axis.step(m, r, dt); }, law_);
    }
    bool configured() const noexcept { return configured_; }
    void reset() noexcept {
        std::visit([](auto& axis) { axis.reset(); }, law_);
    }
    double k1() const noexcept {
        return std::visit([](const auto& axis) { return axis.k1(); }, law_);
    }
    double k2() const noexcept {
        return std::visit([](const auto& axis) { return axis.k2(); }, law_);
    }
    double disturbance_estimate() const noexcept {
        return std::visit([](const auto& axis) { return axis.disturbance_estimate(); }, law_);
    }
    const AxisCounters& counters() const noexcept {
        return std::visit([](const auto& axis) -> const AxisCounters& { return axis.counters(); },
                          law_);
    }

private:
    using Law = Laws::Law;

    template <class Axis>
    ConfigCheck configure_as(const typename Axis::params_type& p) noexcept {
        Axis axis;
        ConfigCheck c = axis.configure(p);
        if (c) law_ = axis;
        return c;
    }

    Law law_{};
    bool configured_ = false;
};

}  // namespace slflc
