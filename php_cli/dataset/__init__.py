"""Datasets on disk: format and version, atomic resumable writer, reader, merge, validation.

``format`` owns the layout and the version rule, ``writer`` the atomic resumable
``DatasetWriter``, ``reader`` ``Dataset`` and ``validate``, ``merge`` merging,
``scene_codec`` the raw frame's ``scene.*`` columns and ``schema_io`` the JSON schema files.
"""

from php_cli.dataset.format import FORMAT_VERSION, DatasetError, read_info
from php_cli.dataset.merge import merge
from php_cli.dataset.reader import Dataset, validate
from php_cli.dataset.writer import DatasetWriter

__all__ = ["FORMAT_VERSION", "Dataset", "DatasetError", "DatasetWriter", "merge", "read_info", "validate"]
