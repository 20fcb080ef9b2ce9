"""The core as Python sees it: the laws (``make_axis``), their parameters, the estimates and the one
input error every layer raises. Imports nothing of slflc but the C++ extension ``slflc._core``."""

from slflc.core.errors import InputError
from slflc.core.estimates import plausible
from slflc.core.laws import field_names, make_axis, make_params
from slflc.core.parameters import declarations, parameter_table_markdown

__all__ = [
    "InputError", "plausible", "field_names", "make_axis", "make_params", "declarations",
    "parameter_table_markdown",
]
