"""The model cards shipped with vida_bayes (installed as ``vida_bayes.models``; read them here)."""
