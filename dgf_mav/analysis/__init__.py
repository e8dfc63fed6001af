"""Judging and showing flights: :mod:`metrics` (the same rules for sim and fly) and :mod:`report`
(figures from a record)."""
