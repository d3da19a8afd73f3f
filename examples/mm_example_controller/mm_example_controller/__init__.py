"""A user's own arm controller for the mm experiment: a PD law on the joint angles (docs/extending.md)."""
