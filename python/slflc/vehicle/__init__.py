"""The vehicle layer: what a real (or simulated) vehicle gives and takes, its logs among them."""
