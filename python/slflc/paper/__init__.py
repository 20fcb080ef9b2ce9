"""The paper's studies, each reproducible from Python or ``slflc reproduce``."""
