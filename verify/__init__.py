"""Rollout verifier: LTL acceptance and Type-A/B security of logged runs."""
