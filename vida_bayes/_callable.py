"""Let ``vida_bayes.<stage>(...)`` call the stage's function even once the subpackage is imported.

``vida_bayes`` exports the functions ``track``, ``fit`` and ``simulate``
lazily, but importing the subpackage of the same name binds the *module* to
that attribute of the package; making the module callable keeps both
``vida_bayes.fit(...)`` and ``vida_bayes.fit.paper_estimate`` working.
"""
from __future__ import annotations

import sys


def make_callable(module_name: str, function_name: str) -> None:
    """Make ``sys.modules[module_name]`` callable, forwarding to its ``function_name``."""
    module = sys.modules[module_name]

    class _CallableModule(type(module)):
        def __call__(self, *args, **kwargs):
            return getattr(self, function_name)(*args, **kwargs)

    module.__class__ = _CallableModule
