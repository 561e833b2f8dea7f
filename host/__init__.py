"""Learner hosts: gateway computers that carry many agents' learners (numpy allowed here)."""
