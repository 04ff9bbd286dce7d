"""Learning: the config, the estimators, the readable learner and its compiled twin, the trainer."""
