"""A scenario: the schema of its TOML file, the one reader and writer, the presets, the core's
structs configured from it and the stability of its loops. Imports only ``slflc.core``."""
