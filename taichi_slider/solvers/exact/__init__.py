"""The event-driven exact solver (docs/MODEL.md, "The exact solution"): cluster normal
modes between events, found by root finding."""
