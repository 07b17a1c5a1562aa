"""Learners written from scratch with flax and optax."""
