"""The core as Python sees it: the laws (``make_axis``), their parameters, the estimates and the one
input error every layer raises. Imports nothing of slflc but the C++ extension ``slflc._core``."""
