"""Many tracks files fitted as ``vida fit`` fits one: ``vida fit A.csv B.csv ...`` or ``vida fit FOLDER``.

* :func:`fit_batch` — fit every file on the batch executor (:mod:`vida_bayes.batch`) into one fit
  folder each under ``--out``, with an index of them; resumable.
"""
from ._run import fit_batch, tracks_files

__all__ = ["fit_batch", "tracks_files"]
