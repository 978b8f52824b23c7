"""Tasks after the paper's four: scenes with objects, seeded initial states, subtask detectors."""
