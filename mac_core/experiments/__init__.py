"""Experiments: protocols, statistics, the verdict, sweeps, the study, the MLMC and mixing labs."""
