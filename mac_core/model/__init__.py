"""The grid world and its MDP: maps and presets, the tabular model, state features, the gymnasium env."""
