"""The onboard learner: encoders, rewards and tabular SARSA in pure Python (no numpy)."""
