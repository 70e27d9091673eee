"""Evaluation against ground truth and the paper (ALGORITHM.md sections 6-7): a library.

:mod:`.metrics` holds the plain metric functions, :mod:`.paper` the paper's figures and
Table I; :mod:`.evaluate`, :mod:`.demo` and :mod:`.reproduce` compute and write what the
``evaluate``, ``demo`` and ``reproduce`` commands show, and return it (the commands in
:mod:`slipslide.cli` print). This package may read simulator output; the estimators
never import it.
"""
