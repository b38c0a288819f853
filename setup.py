"""Packaging that pyproject.toml cannot say: ship the cards in models/ as ``vida_bayes.models``.

The cards stay at the top of the repository, where users read them; setuptools' ``package_dir``
maps that folder into the package, so wheels carry them and ``importlib.resources`` finds them
(see ``vida_bayes/_resources.py``).  Everything else is in pyproject.toml.
"""
from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["vida_bayes", "vida_bayes.*"]), "vida_bayes.report.templates",
              "vida_bayes.models", "vida_bayes.models.scenes"],
    package_dir={"vida_bayes.models": "models"},
)
