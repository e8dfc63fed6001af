"""Flight records: an append-only directory per run, written so that ``kill -9`` loses almost nothing.

:mod:`writer` appends rows and events as they happen; :mod:`reader` opens a record, complete or not.
"""
from dgf_mav.record.reader import Record, read_record
from dgf_mav.record.writer import FORMAT, RecordWriter, sample_dtype, write_json

__all__ = ["FORMAT", "Record", "RecordWriter", "read_record", "sample_dtype", "write_json"]
