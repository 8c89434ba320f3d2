"""Layer: command lines. Every ``scripts/*.py`` is a thin wrapper of one module here.

- :mod:`.common`: the shared argument types, one-line errors, limits and progress bar;
- :mod:`.run`, :mod:`.report`, :mod:`.sweep`, :mod:`.endurance`, :mod:`.ablation`, :mod:`.modes`,
  :mod:`.bench`: one command line each.

The top layer: it may import any other; nothing in the package imports it (only ``scripts/``).
"""
