"""`slflc analyze`'s table keeps its columns apart at any size of gain."""

from slflc.scenario import stability
from slflc.scenario.schema import Scenario


def test_large_gains_stay_in_their_columns():
    result = stability.analyze(Scenario())
    result["x"].pid.update(kp=2004.3002, ki=250.0, kd=12345.678)
    header, *rows = stability.format_analysis(result).splitlines()
    x = next(r for r in rows if r.startswith("x "))
    assert x.split()[:4] == ["x", "2004.300", "250.000", "12345.678"]
    # every value ends (numbers) where its heading ends: the columns line up
    for name, value in (("kp", "2004.300"), ("ki", "250.000"), ("kd", "12345.678")):
        assert header.index(f" {name}") + len(name) + 1 == x.index(value) + len(value)
