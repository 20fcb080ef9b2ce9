"""Flying a scenario in the simulator: the flight, its response, its metrics and exit status, and the
Python position controller."""
