"""Building the core's controller parameters from plain Python values.

The control laws live in C++ (``slflc._core``); this module only fills their parameter structs
and lets the core validate them, so a wrong value fails with the core's one-line message.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from slflc import _core
import numpy as np

from slflc.core.errors import InputError, short_repr

#: the laws' keys, in the order of the core's law registry (slflc/controller.hpp)
LAWS = tuple(_core.laws)
#: each law's label, parameter struct and axis class, as the registry declares them
LAW_LABELS = {name: law["label"] for name, law in _core.laws.items()}
LAW_PARAMS = {name: law["params"] for name, law in _core.laws.items()}
LAW_AXES = {name: law["axis"] for name, law in _core.laws.items()}
LIMIT_FIELDS = ("command_min", "command_max", "acceleration_filter_tau")


def field_names(law: str) -> list[str]:
    cls = LAW_PARAMS[law]
    names = [n for n in dir(cls()) if not n.startswith("_") and n != "limits"]
    return names + list(LIMIT_FIELDS)


def make_params(law: str, values: Mapping[str, Any] | None = None, **fields: Any):
    """Parameters of ``law`` (a key of :data:`LAWS`, e.g. 'sl_flc', 'l1') from keyword values.

    ``None`` means unset (NaN in the core). Raises ValueError naming an unknown or invalid field.
    """
    if law not in LAWS:
        raise InputError(f"law: must be one of {', '.join(LAWS)} (got {law!r})")
    params = LAW_PARAMS[law]()
    merged = {**(values or {}), **fields}
    limits = params.limits
    for name, value in merged.items():
        target = limits if name in LIMIT_FIELDS else params
        if name not in LIMIT_FIELDS and (name.startswith("_") or not hasattr(params, name)):
            raise InputError(
                f"{name}: unknown field for {law}; allowed: {', '.join(field_names(law))}"
            )
        if value is None:
            value = math.nan
        if isinstance(value, (bool, np.bool_)) and not isinstance(getattr(target, name), bool):
            # a number's field: True is no gain of 1.0 (allow_unstable and the like take bools)
            raise InputError(f"{name}: must be a number (got {bool(value)})")
        try:
            setattr(target, name, value)
        except TypeError:
            raise InputError(f"{name}: must be a number (got {short_repr(value)})") from None
    params.limits = limits
    try:
        _core.check_params(params)
    except ValueError as exc:  # the core's range check, naming its field
        raise InputError(str(exc)) from None
    return params


def make_axis(law: str, values: Mapping[str, Any] | None = None, **fields: Any):
    """A C++ axis controller of ``law`` configured from keyword values."""
    params = make_params(law, values, **fields)  # checks the law's name first
    return LAW_AXES[law](params)
