// One declaration per parameter. A parameter struct of the simulator is written as a list
//
//     #define SLFLC_FOO_PARAMETERS(P)
//         P(double, name, lo, hi, bounds, "unit", "description", default...)
//
// from which SLFLC_PARAMETER_STRUCT makes the struct (its fields and defaults), the table of
// ParameterInfo (name, kind, range, unit, description) and a visitor. Everything else is derived
// from those: check_parameters() (the range check of every field, whose message names the scenario
// key), the Python bindings (one def_rw per field) and the scenario schema with its defaults.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "slflc/axis.hpp"
#include "slflc/sim/vec.hpp"

namespace slflc::sim {

enum class ParameterKind : std::uint8_t { real, vector, flag, integer };

// Which ends of [lo, hi] are allowed; the *_or_unset kinds also allow NaN ("unset", the
// declared default of such a parameter).
enum class Bounds : std::uint8_t { closed, open_below, open_above, open, closed_or_unset, open_below_or_unset };

inline bool open_below(Bounds b) noexcept {
    return b == Bounds::open_below || b == Bounds::open || b == Bounds::open_below_or_unset;
}
inline bool open_above(Bounds b) noexcept { return b == Bounds::open_above || b == Bounds::open; }
inline bool may_be_unset(Bounds b) noexcept {
    return b == Bounds::closed_or_unset || b == Bounds::open_below_or_unset;
}

struct ParameterInfo {
    const char* name;  // the field and the scenario key
    ParameterKind kind;
    double lo, hi;
    Bounds bounds;
    const char* unit;
    const char* description;
    bool required;  // declared without a default: a scenario must give it
};

template <class T>
struct parameter_kind_of;
template <>
struct parameter_kind_of<double> {
    static constexpr ParameterKind value = ParameterKind::real;
};
template <>
struct parameter_kind_of<Vec3> {
    static constexpr ParameterKind value = ParameterKind::vector;
};
template <>
struct parameter_kind_of<int> {
    static constexpr ParameterKind value = ParameterKind::integer;
};
template <>
struct parameter_kind_of<bool> {
    static constexpr ParameterKind value = ParameterKind::flag;
};

inline bool in_range(const ParameterInfo& p, double v) noexcept {
    if (std::isnan(v) && may_be_unset(p.bounds)) return true;
    if (!std::isfinite(v)) return false;
    if (open_below(p.bounds) ? !(v > p.lo) : !(v >= p.lo)) return false;
    return open_above(p.bounds) ? v < p.hi : v <= p.hi;
}

inline ConfigCheck range_error(const char* section, const ParameterInfo& p, double v) noexcept {
    ConfigCheck c;
    c.ok = false;
    std::snprintf(c.field, sizeof(c.field), "%s%s%s", section, *section ? "." : "", p.name);
    std::snprintf(c.message, sizeof(c.message), "%s: must be in %c%g, %g%c%s (got %g)", c.field,
                  open_below(p.bounds) ? '(' : '[', p.lo, p.hi, open_above(p.bounds) ? ')' : ']',
                  may_be_unset(p.bounds) ? " or unset" : "", v);
    return c;
}

inline ConfigCheck check_value(const char* section, const ParameterInfo& p, double v) noexcept {
    if (!in_range(p, v)) return range_error(section, p, v);
    return {};
}

inline ConfigCheck check_value(const char* section, const ParameterInfo& p, const Vec3& v) noexcept {
    for (double c : {v.x, v.y, v.z})
        if (!in_range(p, c)) return range_error(section, p, c);
    return {};
}

inline ConfigCheck check_value(const char* section, const ParameterInfo& p, int v) noexcept {
    return check_value(section, p, static_cast<double>(v));
}

inline ConfigCheck check_value(const char*, const ParameterInfo&, bool) noexcept { return {}; }

// The declaration of a struct's parameters: specialised by SLFLC_PARAMETER_STRUCT.
template <class T>
struct Parameters;

// The declaration of T's parameter `name` (nullptr if T declares none of that name).
template <class T>
const ParameterInfo* declared(const char* name) noexcept {
    for (const ParameterInfo& info : Parameters<T>::info)
        if (std::strcmp(info.name, name) == 0) return &info;
    return nullptr;
}

// Every field of `params` against its declared range; the message names `section.key`.
template <class T>
ConfigCheck check_parameters(const T& params, const char* section = Parameters<T>::section) noexcept {
    ConfigCheck result;
    Parameters<T>::visit(params, [&](const ParameterInfo& info, const auto& value) {
        if (result.ok) result = check_value(section, info, value);
    });
    return result;
}

}  // namespace slflc::sim

#define SLFLC_PARAMETER_FIELD(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...) \
    TYPE NAME{__VA_ARGS__};
#define SLFLC_PARAMETER_INFO(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...)             \
    ::slflc::sim::ParameterInfo{#NAME, ::slflc::sim::parameter_kind_of<TYPE>::value, LO, HI, \
                                ::slflc::sim::Bounds::BOUNDS, UNIT, DESCRIPTION,             \
                                (#__VA_ARGS__)[0] == '\0'},
#define SLFLC_PARAMETER_MEMBER(TYPE, NAME, LO, HI, BOUNDS, UNIT, DESCRIPTION, ...) \
    f(info[index++], &Struct::NAME);

// A struct whose fields are all declared by LIST, and its Parameters<> specialisation; SECTION
// is where its keys live in a scenario file ("vehicle", "disturbances.wind", ...). Use inside
// namespace slflc::sim.
#define SLFLC_PARAMETER_STRUCT(STRUCT, SECTION, LIST) \
    struct STRUCT {                                   \
        LIST(SLFLC_PARAMETER_FIELD)                   \
    };                                                \
    SLFLC_DECLARE_PARAMETERS(STRUCT, SECTION, LIST)

// The Parameters<> specialisation of a struct that holds the fields LIST declares (among others).
#define SLFLC_DECLARE_PARAMETERS(STRUCT, SECTION, LIST)                                   \
    template <>                                                                           \
    struct Parameters<STRUCT> {                                                           \
        using Struct = STRUCT;                                                            \
        static constexpr const char* section = SECTION;                                   \
        static constexpr ::slflc::sim::ParameterInfo info[] = {LIST(SLFLC_PARAMETER_INFO)}; \
        static constexpr int count = sizeof(info) / sizeof(info[0]);                      \
        /* f(info, &Struct::field) for every declared field, in order */                  \
        template <class F>                                                                \
        static void each_member(F&& f) {                                                  \
            int index = 0;                                                                \
            LIST(SLFLC_PARAMETER_MEMBER)                                                  \
            (void)index;                                                                  \
        }                                                                                 \
        template <class S, class F>                                                       \
        static void visit(S& params, F&& visitor) {                                       \
            each_member([&](const ::slflc::sim::ParameterInfo& i, auto member) {          \
                visitor(i, params.*member);                                               \
            });                                                                           \
        }                                                                                 \
    };
