"""Flight records: an append-only directory per run, written so that ``kill -9`` loses almost nothing.

:mod:`writer` appends rows and events as they happen; :mod:`reader` opens a record, complete or not.
"""
from dgf_mav.record.reader import Record, read_record
from dgf_mav.record.truth import TruthWriter, read_truth
from dgf_mav.record.writer import FORMAT, RecordWriter, sample_dtype, write_json

__all__ = ["FORMAT", "Record", "RecordWriter", "TruthWriter", "read_record", "read_truth", "sample_dtype", "write_json"]
