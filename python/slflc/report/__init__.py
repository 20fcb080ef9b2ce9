"""What a flight or a study leaves for a reader: figures, HTML/Markdown reports, summaries and prose."""
