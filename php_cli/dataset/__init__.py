"""Datasets on disk: format and version, atomic resumable writer, reader, merge, validation."""
