"""The scene cards shipped with vida_bayes (installed as ``vida_bayes.models.scenes``)."""
