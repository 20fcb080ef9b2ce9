"""InputError is one line whatever it quotes, and a law's numeric fields take numbers only."""

import numpy as np
import pytest

from slflc import make_axis
from slflc.core.errors import InputError, short_repr
from slflc.core.laws import make_params


def test_an_input_error_folds_a_multi_line_repr_into_one_line():
    value = np.arange(12.0).reshape(4, 3)
    assert "\n" in repr(value)  # numpy's repr spans lines
    assert "\n" not in str(InputError(f"x: got {value!r}"))
    assert str(InputError("a\n   b\tc")) == "a b c"
    assert "\n" not in short_repr(np.zeros((50, 50))) and len(short_repr(np.zeros((50, 50)))) <= 60


@pytest.mark.parametrize("value", [np.ones((3, 3)), np.zeros(2), [1.0, 2.0], "1.0", {"k": 1}])
def test_a_field_given_something_else_than_a_number_is_one_line(value):
    with pytest.raises(InputError) as caught:
        make_params("flc", k1=value)
    message = str(caught.value)
    assert message.startswith("k1: must be a number (got ") and "\n" not in message


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_a_bool_is_not_a_gain(value):
    # True would be the gain 1.0 to the C++ binding: refused, naming the field
    with pytest.raises(InputError, match=r"^k1: must be a number \(got (True|False)\)$"):
        make_axis("flc", k1=value)
    make_axis("flc", k1=1.0)  # the number itself is fine
