"""Experiment sweeps: the paper's figures (``paper``) and scaling (``scale``).

``python -m deeprm.experiments --help`` lists the subcommands. Every run is an ordinary
``train.py`` run directory under ``--out`` (see :mod:`deeprm.experiments.runner`).
"""
